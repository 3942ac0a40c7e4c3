//! Logging: human-readable lines on stderr and JSON lines appended to `log.jsonl`.
//!
//! Structured events are ordinary `tracing` events with target [`EVENT_TARGET`] and a field
//! `event` (`start`, `progress`, `checkpoint`, `end`, ...). The [`JsonLines`] layer writes
//! each of them — and every warning or error from any target — as one JSON object per line,
//! with `ts` (UTC, RFC 3339, milliseconds) and `level` added, all other fields at top level
//! (non-finite floats become `null`). The stderr layer prints only the human `message`.

use std::fs::{File, OpenOptions};
use std::io::{IsTerminal, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;
use std::sync::Mutex;

use serde_json::{Map, Value};
use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::filter::LevelFilter;
use tracing_subscriber::layer::{Context, Layer, SubscriberExt};
use tracing_subscriber::Registry;

/// The `tracing` target of the structured run events that go to `log.jsonl`.
pub const EVENT_TARGET: &str = "spate::event";

/// What the driver prints on stderr.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StderrLog {
    /// Human-readable lines at this level and above.
    Human(Level),
    /// Nothing on stderr (the caller shows its own progress, e.g. a progress bar).
    Off,
}

/// A `tracing` layer appending JSON lines to a file (`log.jsonl`).
pub struct JsonLines {
    file: Mutex<File>,
}

impl JsonLines {
    /// Opens `path` for appending (created with mode 0600).
    pub fn open(path: &Path) -> std::io::Result<JsonLines> {
        let file = OpenOptions::new()
            .append(true)
            .create(true)
            .mode(0o600)
            .open(path)?;
        Ok(JsonLines {
            file: Mutex::new(file),
        })
    }
}

struct JsonVisitor<'a>(&'a mut Map<String, Value>);

impl Visit for JsonVisitor<'_> {
    fn record_f64(&mut self, field: &Field, value: f64) {
        let v = serde_json::Number::from_f64(value)
            .map(Value::Number)
            .unwrap_or(Value::Null);
        self.0.insert(field.name().to_string(), v);
    }
    fn record_i64(&mut self, field: &Field, value: i64) {
        self.0.insert(field.name().to_string(), Value::from(value));
    }
    fn record_u64(&mut self, field: &Field, value: u64) {
        self.0.insert(field.name().to_string(), Value::from(value));
    }
    fn record_bool(&mut self, field: &Field, value: bool) {
        self.0.insert(field.name().to_string(), Value::from(value));
    }
    fn record_str(&mut self, field: &Field, value: &str) {
        // An empty string stands for "none" (tracing has no optional field values).
        let v = if value.is_empty() {
            Value::Null
        } else {
            Value::from(value)
        };
        self.0.insert(field.name().to_string(), v);
    }
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        self.0
            .insert(field.name().to_string(), Value::from(format!("{value:?}")));
    }
}

impl<S: Subscriber> Layer<S> for JsonLines {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        let meta = event.metadata();
        let level = *meta.level();
        if meta.target() != EVENT_TARGET && level > Level::WARN {
            return;
        }
        let mut map = Map::new();
        map.insert(
            "ts".into(),
            Value::from(spate_jobs::Timestamp::now().to_string()),
        );
        map.insert("level".into(), Value::from(level.as_str().to_lowercase()));
        event.record(&mut JsonVisitor(&mut map));
        if !map.contains_key("event") {
            let kind = if level == Level::ERROR {
                "error"
            } else {
                "warning"
            };
            map.insert("event".into(), Value::from(kind));
        }
        let Ok(mut line) = serde_json::to_vec(&Value::Object(map)) else {
            return;
        };
        line.push(b'\n');
        if let Ok(mut f) = self.file.lock() {
            // A log line that cannot be written (disk full) must not stop the run: the
            // checkpoint and frame writes report that condition with exit 74.
            let _ = f.write_all(&line);
        }
    }
}

/// The subscriber of one run: [`JsonLines`] on `log` (when it could be opened) plus the
/// human stderr layer.
pub fn subscriber(log: Option<JsonLines>, stderr: StderrLog) -> impl Subscriber + Send + Sync {
    let level = match stderr {
        StderrLog::Human(l) => LevelFilter::from_level(l),
        StderrLog::Off => LevelFilter::OFF,
    };
    let human = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_target(false)
        .with_ansi(std::io::stderr().is_terminal())
        .fmt_fields(tracing_subscriber::fmt::format::debug_fn(
            |w, field, value| {
                if field.name() == "message" {
                    write!(w, "{value:?}")
                } else {
                    Ok(())
                }
            },
        ))
        .with_filter(level);
    Registry::default().with(log).with(human)
}
