//! Polygons of initial water (a reservoir outline): validation, point-in-polygon, and the
//! small GeoJSON subset that holds one.

use crate::error::SceneError;
use std::path::Path;

/// A polygon: an exterior ring and optional holes, each ring closed (last vertex = first).
#[derive(Clone, Debug, PartialEq)]
pub struct Polygon {
    /// Rings; ring 0 is the exterior, the rest are holes.
    pub rings: Vec<Vec<[f64; 2]>>,
}

/// Why `ring` is not a valid closed simple ring, or `None`.
pub fn ring_problem(ring: &[[f64; 2]]) -> Option<String> {
    if ring.iter().flatten().any(|c| !c.is_finite()) {
        return Some("has a non-finite coordinate".into());
    }
    if ring.len() < 4 {
        return Some(format!(
            "has {} vertices; a closed polygon needs at least 4 (3 corners and the first repeated at the end)",
            ring.len()
        ));
    }
    let (first, last) = (ring[0], ring[ring.len() - 1]);
    if first != last {
        return Some(format!(
            "does not close: the last vertex {last:?} must repeat the first {first:?}"
        ));
    }
    // no two non-adjacent edges may cross (O(n²), polygons here are small)
    let n = ring.len() - 1;
    for i in 0..n {
        for j in i + 1..n {
            let adjacent = j == i + 1 || (i == 0 && j == n - 1);
            if adjacent {
                continue;
            }
            if segments_cross(ring[i], ring[i + 1], ring[j], ring[j + 1]) {
                return Some(format!(
                    "crosses itself: edge {} ({:?} → {:?}) meets edge {} ({:?} → {:?})",
                    i + 1,
                    ring[i],
                    ring[i + 1],
                    j + 1,
                    ring[j],
                    ring[j + 1]
                ));
            }
        }
    }
    if signed_area(ring).abs() <= 0.0 {
        return Some("has zero area".into());
    }
    None
}

fn signed_area(ring: &[[f64; 2]]) -> f64 {
    ring.windows(2)
        .map(|w| w[0][0] * w[1][1] - w[1][0] * w[0][1])
        .sum::<f64>()
        * 0.5
}

fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

fn segments_cross(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let (o1, o2) = (orient(a, b, c), orient(a, b, d));
    let (o3, o4) = (orient(c, d, a), orient(c, d, b));
    if o1 * o2 < 0.0 && o3 * o4 < 0.0 {
        return true;
    }
    let on = |p: [f64; 2], q: [f64; 2], r: [f64; 2], o: f64| {
        o == 0.0
            && r[0] >= p[0].min(q[0])
            && r[0] <= p[0].max(q[0])
            && r[1] >= p[1].min(q[1])
            && r[1] <= p[1].max(q[1])
    };
    on(a, b, c, o1) || on(a, b, d, o2) || on(c, d, a, o3) || on(c, d, b, o4)
}

/// Even–odd test of one closed ring.
fn in_ring(ring: &[[f64; 2]], p: [f64; 2]) -> bool {
    let mut inside = false;
    for w in ring.windows(2) {
        let (a, b) = (w[0], w[1]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                inside = !inside;
            }
        }
    }
    inside
}

impl Polygon {
    /// Whether `p` is inside the exterior ring and outside every hole.
    pub fn contains(&self, p: [f64; 2]) -> bool {
        match self.rings.split_first() {
            None => false,
            Some((outer, holes)) => in_ring(outer, p) && !holes.iter().any(|h| in_ring(h, p)),
        }
    }

    /// Bounding box `(min, max)` of the exterior ring.
    pub fn bounds(&self) -> ([f64; 2], [f64; 2]) {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in self.rings.first().into_iter().flatten() {
            for c in 0..2 {
                lo[c] = lo[c].min(p[c]);
                hi[c] = hi[c].max(p[c]);
            }
        }
        (lo, hi)
    }

    /// Reads a polygon from a GeoJSON file: a `Polygon` geometry, a `Feature` holding one,
    /// or a `FeatureCollection` with exactly one polygon feature. Every ring is validated.
    pub fn read_geojson(path: &Path) -> Result<Polygon, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let bad = |line: usize, message: String| SceneError::DataFile {
            path: path.to_path_buf(),
            line,
            message,
        };
        let v: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| bad(e.line(), format!("is not valid JSON: {e}")))?;
        let geometry = find_polygon(&v).map_err(|m| bad(0, m))?;
        let coords = geometry
            .get("coordinates")
            .and_then(|c| c.as_array())
            .ok_or_else(|| bad(0, "the Polygon has no `coordinates` array of rings".into()))?;
        let mut rings = Vec::new();
        for (k, ring) in coords.iter().enumerate() {
            let pts = ring.as_array().ok_or_else(|| {
                bad(
                    0,
                    format!("ring {k} of the Polygon is not an array of [x, y] positions"),
                )
            })?;
            let mut out = Vec::with_capacity(pts.len());
            for (i, p) in pts.iter().enumerate() {
                let xy = p
                    .as_array()
                    .filter(|a| a.len() >= 2)
                    .and_then(|a| Some([a[0].as_f64()?, a[1].as_f64()?]))
                    .ok_or_else(|| {
                        bad(
                            0,
                            format!("ring {k}, position {i} is `{p}`, expected [x, y] numbers"),
                        )
                    })?;
                out.push(xy);
            }
            if let Some(why) = ring_problem(&out) {
                return Err(bad(0, format!("ring {k} of the Polygon {why}")));
            }
            rings.push(out);
        }
        if rings.is_empty() {
            return Err(bad(0, "the Polygon has no rings".into()));
        }
        Ok(Polygon { rings })
    }
}

fn find_polygon(v: &serde_json::Value) -> Result<&serde_json::Value, String> {
    let ty = v.get("type").and_then(|t| t.as_str()).unwrap_or("");
    match ty {
        "Polygon" => Ok(v),
        "Feature" => v
            .get("geometry")
            .ok_or_else(|| "the Feature has no `geometry`".to_string())
            .and_then(find_polygon),
        "FeatureCollection" => {
            let features = v
                .get("features")
                .and_then(|f| f.as_array())
                .ok_or_else(|| "the FeatureCollection has no `features` array".to_string())?;
            let polys: Vec<_> = features
                .iter()
                .filter_map(|f| find_polygon(f).ok())
                .collect();
            match polys.as_slice() {
                [one] => Ok(one),
                other => Err(format!(
                    "the FeatureCollection holds {} polygon features; expected exactly 1",
                    other.len()
                )),
            }
        }
        other => Err(format!(
            "has type `{other}`; expected a Polygon, a Feature with a Polygon geometry, or a FeatureCollection with one"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rings_must_close_and_not_cross() {
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]];
        assert_eq!(ring_problem(&sq), None);
        let open = &sq[..4];
        assert!(ring_problem(open).unwrap().contains("does not close"));
        let bow = [[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0], [0.0, 0.0]];
        assert!(ring_problem(&bow).unwrap().contains("crosses itself"));
        assert!(ring_problem(&sq[..3]).unwrap().contains("at least 4"));
    }

    #[test]
    fn holes_are_outside() {
        let outer = vec![[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0], [0.0, 0.0]];
        let hole = vec![[1.0, 1.0], [3.0, 1.0], [3.0, 3.0], [1.0, 3.0], [1.0, 1.0]];
        let p = Polygon {
            rings: vec![outer, hole],
        };
        assert!(p.contains([0.5, 0.5]));
        assert!(!p.contains([2.0, 2.0]));
        assert!(!p.contains([5.0, 2.0]));
    }
}
