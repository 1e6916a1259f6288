//! A hand model's sizes, proportions and components: `wildhand model info --json`, and the
//! Python package's `inspect`.

use crate::keypoints::{INDEX_MCP, KEYPOINT_NAMES, LITTLE_MCP, MIDDLE_TIP, WRIST};
use crate::{HandModel, ManoData, Params, PoseConfig, PoseSpace, Result, Side};
use serde::{Deserialize, Serialize};

/// What a model is. The fields are in name order, as the file has them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelInfo {
    /// Triangles.
    pub faces: usize,
    /// The fingertip vertices (thumb, index, middle, ring, little).
    pub fingertips: [u32; 5],
    /// The distance between the index and little knuckles of the flat rest hand (metres).
    pub index_to_little_knuckles_m: f64,
    /// Joints (MANO's).
    pub joints: usize,
    /// The 21 keypoints' names, in order.
    pub keypoint_order: Vec<String>,
    /// Keypoints: the joints and the fingertips.
    pub keypoints: usize,
    /// Non-zero pose-corrective blend shape entries.
    pub nonzero_pose_correctives: usize,
    /// Shape components.
    pub num_betas: usize,
    /// Pose components (PCA over the 45 axis-angle values).
    pub pose_components: usize,
    /// The built-in hand's shape components' names (none for a file's model).
    pub shape_components: Option<Vec<String>>,
    /// The model's side.
    pub side: Side,
    /// Where the model came from.
    pub source: String,
    /// Mesh vertices.
    pub vertices: usize,
    /// The distance from the wrist to the middle fingertip of the flat rest hand (metres).
    pub wrist_to_middle_tip_m: f64,
}

impl ModelInfo {
    /// The model's information; `source` names where it came from, and `shape_names` the
    /// shape components where they have names (the built-in hand's).
    pub fn of(data: &ManoData, source: String, shape_names: Option<&[&str]>) -> Result<ModelInfo> {
        let model = HandModel::<f64>::new(data.clone())?;
        let cfg = PoseConfig { space: PoseSpace::AxisAngle, flat_hand_mean: true };
        let rest = model.forward(&cfg, &Params { betas: &vec![0.0; model.num_betas()], pose: &[0.0; 45], global_orient: &[0.0; 3] })?;
        let at = |k: usize| &rest.keypoints[3 * k..3 * k + 3];
        Ok(ModelInfo {
            faces: data.faces.len(),
            fingertips: data.tips,
            index_to_little_knuckles_m: crate::linalg::distance(at(INDEX_MCP), at(LITTLE_MCP)),
            joints: crate::data::NUM_JOINTS,
            keypoint_order: KEYPOINT_NAMES.iter().map(|s| s.to_string()).collect(),
            keypoints: crate::keypoints::NUM_KEYPOINTS,
            nonzero_pose_correctives: data.posedirs.iter().filter(|x| **x != 0.0).count(),
            num_betas: data.num_betas,
            pose_components: 45,
            shape_components: shape_names.map(|n| n.iter().map(|s| s.to_string()).collect()),
            side: data.side,
            source,
            vertices: data.num_vertices(),
            wrist_to_middle_tip_m: crate::linalg::distance(at(WRIST), at(MIDDLE_TIP)),
        })
    }
}
