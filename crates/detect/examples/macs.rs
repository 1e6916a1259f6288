//! The work in each of the two models (multiply-adds per operator kind), to read the
//! profile against: `cargo run --release -p wildhand-detect --example macs`. With
//! `--by-shape`, the layers and multiply-adds of each convolution's shapes, named as `prof
//! --by-shape` names them, so that its times read as multiply-adds a second.
use wildhand_detect::tflite::{Graph, Op};
fn main() {
    let by_shape = std::env::args().any(|a| a == "--by-shape");
    let dir = wildhand_detect::models::default_dir();
    for file in ["palm_detection_full.tflite", "hand_landmark_full.tflite"] {
        let g = Graph::parse(&std::fs::read(dir.join(file)).unwrap()).unwrap();
        let (mut conv, mut dw, mut n1, mut nk, mut nd, mut elems) = (0u64, 0u64, 0, 0, 0, 0u64);
        let mut kinds = std::collections::BTreeMap::new();
        let mut shapes = std::collections::BTreeMap::<String, (usize, u64)>::new();
        for node in &g.nodes {
            let o = &g.tensors[node.outputs[0]].shape;
            let out: u64 = o.iter().product::<usize>() as u64;
            *kinds.entry(format!("{:?}", node.op).split([' ', '{']).next().unwrap().to_string()).or_insert(0) += 1;
            match &node.op {
                Op::Conv { .. } => {
                    let w = &g.tensors[node.inputs[1] as usize].shape;
                    conv += out * (w[1] * w[2] * w[3]) as u64;
                    let e = shapes.entry(format!("Conv {:?} {:?}", g.tensors[node.inputs[0] as usize].shape, o)).or_default();
                    *e = (e.0 + 1, e.1 + out * (w[1] * w[2] * w[3]) as u64);
                    if w[1] == 1 && w[2] == 1 {
                        n1 += 1
                    } else {
                        nk += 1;
                        println!("  conv {:?} -> {:?} w {:?}", g.tensors[node.inputs[0] as usize].shape, o, w);
                    }
                }
                Op::Depthwise { stride, .. } => {
                    let w = &g.tensors[node.inputs[1] as usize].shape;
                    dw += out * (w[1] * w[2]) as u64;
                    let e = shapes.entry(format!("Depthwise {:?} {:?}", g.tensors[node.inputs[0] as usize].shape, o)).or_default();
                    *e = (e.0 + 1, e.1 + out * (w[1] * w[2]) as u64);
                    nd += 1;
                    if nd < 4 || stride[0] > 1 {
                        println!("  dw {:?} -> {:?} w {:?} s {:?}", g.tensors[node.inputs[0] as usize].shape, o, w, stride);
                    }
                }
                _ => elems += out,
            }
        }
        if by_shape {
            for (k, (n, m)) in &shapes {
                println!("  {:8.3} M MACs in {n:2} layers  {k}", *m as f64 / 1e6);
            }
        }
        println!("{file}: conv {:.1} M MACs ({n1} 1x1, {nk} larger), depthwise {:.1} M ({nd}), other outputs {:.1} M values; {kinds:?}", conv as f64 / 1e6, dw as f64 / 1e6, elems as f64 / 1e6);
    }
}
