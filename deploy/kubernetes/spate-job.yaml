# Kubernetes Job example: one Spate job folder run by spate-worker, resumed after preemption.
#
# The job folder is prepared with `spate submit scene.json` on a volume the pod mounts
# (here a PersistentVolumeClaim "spate-store" holding $SPATE_HOME), e.g. jobs/7.
# The worker records every attempt in jobs/7/manifest.json itself, so `spate list` / `spate
# show 7` on any machine that mounts the store shows the pod's progress.
#
# Exit codes (docs/queue.md): 0 done; 75 checkpointed, resume me (SIGTERM from an eviction or
# preemption, or the end of --budget); 65 bad input, 70 numerical failure, 74 I/O failure.
# podFailurePolicy: exit 75 (and disruptions) start a new pod without counting against
# backoffLimit; 65/70/74 fail the Job at once. The attempt cap is the manifest's
# --max-attempts: past it the worker refuses to start (exit 65), which ends the Job.
apiVersion: batch/v1
kind: Job
metadata:
  name: spate-job-7
spec:
  backoffLimit: 3                 # crashes (other exit codes) retried at most 3 times
  podFailurePolicy:
    rules:
      - action: Ignore            # checkpointed: run again, not counted
        onExitCodes:
          containerName: worker
          operator: In
          values: [75]
      - action: Ignore            # evicted / preempted pods: run again, not counted
        onPodConditions:
          - type: DisruptionTarget
      - action: FailJob           # bad input, numerical or I/O failure: do not retry
        onExitCodes:
          containerName: worker
          operator: In
          values: [65, 70, 74]
  template:
    spec:
      restartPolicy: Never        # required by podFailurePolicy
      # SIGTERM → the worker writes a checkpoint and exits 75: give it time to do so.
      terminationGracePeriodSeconds: 300
      containers:
        - name: worker
          image: registry.example.invalid/spate:latest   # an image with spate-worker on PATH
          command: ["spate-worker", "--job", "/store/jobs/7"]
          env:
            - name: SPATE_HOME
              value: /store
            - name: RAYON_NUM_THREADS
              value: "8"
          resources:
            requests: { cpu: "8", memory: 8Gi }
            limits: { cpu: "8", memory: 8Gi }
          volumeMounts:
            - name: store
              mountPath: /store
      volumes:
        - name: store
          persistentVolumeClaim:
            claimName: spate-store
