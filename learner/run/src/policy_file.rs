//! The trained policy's weights on disk: `RUN_DIR/policy.safetensors`.
//!
//! One f32 tensor `policy` (the flat parameter vector) and metadata that names the network it
//! belongs to, so a file is never loaded into a network of another shape.

use std::fs;
use std::path::Path;

use hiu_shared::file::replace_synced;
use hiu_shared::policy::{Composition, PolicyNet};
use safetensors::tensor::Dtype;
use safetensors::SafeTensors;

pub const POLICY_FILE: &str = "policy.safetensors";
const FORMAT: &str = "hiu-policy-1";
const TENSOR: &str = "policy";

fn shape_metadata(policy: &PolicyNet) -> Vec<(&'static str, String)> {
    let composition = match policy.composition {
        None => "none",
        Some(Composition::WeightedSum) => "weighted-sum",
        Some(Composition::Product) => "product",
    };
    vec![
        ("format", FORMAT.to_string()),
        ("obs_dim", policy.obs_dim.to_string()),
        ("action_dim", policy.action_dim.to_string()),
        ("hidden", policy.hidden.to_string()),
        ("n_composable", policy.n_composable().to_string()),
        ("composition", composition.to_string()),
        ("n_params", policy.n_params().to_string()),
    ]
}

/// Writes the weights atomically: a synced file beside `path`, renamed over it.
pub fn save_policy(path: &Path, policy: &PolicyNet, params: &[f32]) -> Result<(), String> {
    let data = policy_bytes(&shape_metadata(policy), params);
    replace_synced(path, &data).map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// The safetensors file of one f32 tensor, its header written here with the metadata keys in
/// `metadata`'s order: `safetensors::serialize` takes a `HashMap` and writes it in an order that
/// changes from process to process, so the same weights would not give the same bytes.
fn policy_bytes(metadata: &[(&str, String)], params: &[f32]) -> Vec<u8> {
    let entries: Vec<String> = metadata
        .iter()
        .map(|(key, value)| {
            // Names and numbers only: nothing that JSON would need to escape.
            debug_assert!(!key.contains(['"', '\\']) && !value.contains(['"', '\\']));
            format!("\"{key}\":\"{value}\"")
        })
        .collect();
    let data_len = std::mem::size_of_val(params);
    let mut header = format!(
        "{{\"__metadata__\":{{{}}},\"{TENSOR}\":{{\"dtype\":\"F32\",\"shape\":[{}],\"data_offsets\":[0,{data_len}]}}}}",
        entries.join(","),
        params.len()
    );
    // The format pads the header with spaces so that the data starts 8-byte aligned.
    while header.len() % 8 != 0 {
        header.push(' ');
    }
    let mut bytes = Vec::with_capacity(8 + header.len() + data_len);
    bytes.extend_from_slice(&(header.len() as u64).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    bytes.extend_from_slice(bytemuck::cast_slice(params));
    bytes
}

/// Reads weights for `policy`, refusing a file that is damaged or made for another network.
pub fn load_policy(path: &Path, policy: &PolicyNet) -> Result<Vec<f32>, String> {
    let name = path.display();
    let data = fs::read(path).map_err(|e| format!("cannot read {name}: {e}"))?;
    let (_, header) = SafeTensors::read_metadata(&data)
        .map_err(|e| format!("{name} is not a policy file: {e}"))?;
    let metadata = header.metadata().clone().unwrap_or_default();
    for (key, expected) in shape_metadata(policy) {
        let found = metadata.get(key).map(String::as_str).unwrap_or("(missing)");
        if found != expected {
            return Err(format!(
                "{name}: {key} is {found}, the configured policy needs {expected}"
            ));
        }
    }
    let tensors = SafeTensors::deserialize(&data).map_err(|e| format!("{name} is damaged: {e}"))?;
    let tensor = tensors.tensor(TENSOR).map_err(|e| format!("{name}: {e}"))?;
    if tensor.dtype() != Dtype::F32 || tensor.shape() != [policy.n_params()] {
        return Err(format!("{name}: tensor has the wrong type or shape"));
    }
    let params: Vec<f32> = tensor
        .data()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    if let Some(i) = params.iter().position(|p| !p.is_finite()) {
        return Err(format!("{name}: parameter {i} is NaN or infinite"));
    }
    Ok(params)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hiu_shared::Rng;

    #[test]
    fn saved_weights_load_back_and_wrong_or_damaged_files_are_refused() {
        let dir = std::env::temp_dir().join(format!("hiu-policy-file-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join(POLICY_FILE);
        let net = PolicyNet::new(2, 2, 8, 2, Some(Composition::Product)).unwrap();
        let params: Vec<f32> = net.init(&mut Rng::new(1));
        save_policy(&path, &net, &params).unwrap();
        assert_eq!(load_policy(&path, &net).unwrap(), params);
        let first = fs::read(&path).unwrap();
        save_policy(&path, &net, &params).unwrap();
        assert_eq!(fs::read(&path).unwrap(), first, "same weights, same bytes");
        // The header is what safetensors itself would write, apart from the metadata order.
        let metadata: std::collections::HashMap<String, String> = shape_metadata(&net)
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect();
        let view = safetensors::tensor::TensorView::new(
            Dtype::F32,
            vec![params.len()],
            bytemuck::cast_slice(&params),
        )
        .unwrap();
        let theirs = safetensors::serialize([(TENSOR, view)], &Some(metadata)).unwrap();
        assert_eq!(theirs.len(), first.len());
        assert_eq!(theirs[..8], first[..8]);
        assert_eq!(
            theirs[theirs.len() - 4 * params.len()..],
            first[first.len() - 4 * params.len()..]
        );

        let other = PolicyNet::new(2, 2, 8, 2, Some(Composition::WeightedSum)).unwrap();
        let err = load_policy(&path, &other).unwrap_err();
        assert!(
            err.contains("composition is product, the configured policy needs weighted-sum"),
            "{err}"
        );

        let bytes = fs::read(&path).unwrap();
        fs::write(&path, &bytes[..bytes.len() - 10]).unwrap();
        let err = load_policy(&path, &net).unwrap_err();
        assert!(
            err.contains("damaged") || err.contains("not a policy file"),
            "{err}"
        );
        fs::remove_dir_all(&dir).unwrap();
    }
}
