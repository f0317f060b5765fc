//! Foxglove well-known messages: `foxglove.FrameTransform` for joint frames and
//! `foxglove.SceneUpdate` for obstacle cylinders, encoded as JSON to the schemas vendored in
//! `schemas/` (taken from foxglove-sdk's published JSON schemas).
//!
//! Those schemas allow no `null`: a scene item with a non-finite number is skipped (the
//! block's own channel still carries the values, as `null`).

use crate::json::{push_f64, push_str, push_time};
use rexy_runtime::scene::SceneItem;

pub const FRAME_TRANSFORM_NAME: &str = "foxglove.FrameTransform";
pub const FRAME_TRANSFORM_SCHEMA: &str = include_str!("../schemas/FrameTransform.json");
pub const SCENE_UPDATE_NAME: &str = "foxglove.SceneUpdate";
pub const SCENE_UPDATE_SCHEMA: &str = include_str!("../schemas/SceneUpdate.json");

fn finite(xs: &[f64]) -> bool {
    xs.iter().all(|x| x.is_finite())
}

/// Writes `{"k0":v0,"k1":v1,...}` (keys and values paired in order).
fn push_object(buf: &mut Vec<u8>, keys: &[&str], values: &[f64]) {
    buf.push(b'{');
    for (i, (k, v)) in keys.iter().zip(values).enumerate() {
        if i > 0 {
            buf.push(b',');
        }
        buf.push(b'"');
        buf.extend_from_slice(k.as_bytes());
        buf.extend_from_slice(b"\":");
        push_f64(buf, *v);
    }
    buf.push(b'}');
}

fn push_xyz(buf: &mut Vec<u8>, v: &[f64; 3]) {
    push_object(buf, &["x", "y", "z"], v);
}

fn push_quat(buf: &mut Vec<u8>, q: &[f64; 4]) {
    push_object(buf, &["x", "y", "z", "w"], q);
}

/// Writes one `foxglove.FrameTransform` into `buf` (cleared first). False (and `buf` empty)
/// when `item` is not a frame or holds a non-finite number.
pub fn frame_transform(buf: &mut Vec<u8>, t_ns: u64, item: &SceneItem) -> bool {
    buf.clear();
    let SceneItem::Frame { parent, child, translation, rotation } = item else { return false };
    if !finite(translation) || !finite(rotation) {
        return false;
    }
    buf.extend_from_slice(b"{\"timestamp\":");
    push_time(buf, t_ns);
    buf.extend_from_slice(b",\"parent_frame_id\":");
    push_str(buf, parent);
    buf.extend_from_slice(b",\"child_frame_id\":");
    push_str(buf, child);
    buf.extend_from_slice(b",\"translation\":");
    push_xyz(buf, translation);
    buf.extend_from_slice(b",\"rotation\":");
    push_quat(buf, rotation);
    buf.push(b'}');
    true
}

/// Writes one `foxglove.SceneUpdate` with one entity per finite cylinder of `items` (other
/// items ignored) into `buf` (cleared first). Returns the number of entities written.
pub fn scene_update(buf: &mut Vec<u8>, t_ns: u64, items: &[SceneItem]) -> usize {
    buf.clear();
    buf.extend_from_slice(b"{\"deletions\":[],\"entities\":[");
    let mut n = 0;
    for item in items {
        let SceneItem::Cylinder { id, frame, center, rotation, diameter, height, color } = item else { continue };
        if !finite(center) || !finite(rotation) || !finite(color) || !diameter.is_finite() || !height.is_finite() {
            continue;
        }
        if n > 0 {
            buf.push(b',');
        }
        n += 1;
        buf.extend_from_slice(b"{\"timestamp\":");
        push_time(buf, t_ns);
        buf.extend_from_slice(b",\"frame_id\":");
        push_str(buf, frame);
        buf.extend_from_slice(b",\"id\":");
        push_str(buf, id);
        buf.extend_from_slice(
            b",\"lifetime\":{\"sec\":0,\"nsec\":0},\"frame_locked\":false,\"metadata\":[],\
\"arrows\":[],\"cubes\":[],\"spheres\":[],\"cylinders\":[{\"pose\":{\"position\":",
        );
        push_xyz(buf, center);
        buf.extend_from_slice(b",\"orientation\":");
        push_quat(buf, rotation);
        buf.extend_from_slice(b"},\"size\":");
        push_xyz(buf, &[*diameter, *diameter, *height]);
        buf.extend_from_slice(b",\"bottom_scale\":1,\"top_scale\":1,\"color\":{\"r\":");
        push_f64(buf, color[0]);
        buf.extend_from_slice(b",\"g\":");
        push_f64(buf, color[1]);
        buf.extend_from_slice(b",\"b\":");
        push_f64(buf, color[2]);
        buf.extend_from_slice(b",\"a\":");
        push_f64(buf, color[3]);
        buf.extend_from_slice(b"}}],\"lines\":[],\"triangles\":[],\"texts\":[],\"models\":[]}");
    }
    buf.extend_from_slice(b"]}");
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_json_parses_and_skips_non_finite() {
        let mut b = Vec::new();
        let item = SceneItem::Frame {
            parent: "base".into(),
            child: "joint1".into(),
            translation: [1.0, 2.0, 3.5],
            rotation: [0.0, 0.0, 0.0, 1.0],
        };
        assert!(frame_transform(&mut b, 1_500_000_000, &item));
        let v: serde_json::Value = serde_json::from_slice(&b).unwrap();
        assert_eq!(v["timestamp"]["sec"], 1);
        assert_eq!(v["timestamp"]["nsec"], 500_000_000);
        assert_eq!(v["translation"]["z"], 3.5);
        assert_eq!(v["rotation"]["w"], 1.0);
        let bad = SceneItem::Frame {
            parent: "a".into(),
            child: "b".into(),
            translation: [f64::NAN, 0.0, 0.0],
            rotation: [0.0; 4],
        };
        assert!(!frame_transform(&mut b, 0, &bad));
    }

    #[test]
    fn scene_json_parses() {
        let mut b = Vec::new();
        let items = vec![SceneItem::Cylinder {
            id: "inlet1".into(),
            frame: "base".into(),
            center: [0.5, 0.0, 0.2],
            rotation: [0.0, 0.0, 0.0, 1.0],
            diameter: 0.1,
            height: 2.0,
            color: [1.0, 0.0, 0.0, 0.5],
        }];
        assert_eq!(scene_update(&mut b, 0, &items), 1);
        let v: serde_json::Value = serde_json::from_slice(&b).unwrap();
        assert_eq!(v["entities"][0]["cylinders"][0]["size"]["z"], 2.0);
        assert_eq!(v["entities"][0]["id"], "inlet1");
    }
}
