//! `wildhand`: the command-line front end. Each subcommand is a thin layer over the crates.

/// The process's allocator. On the 2-core KVM machine this project is measured on, a 4 KiB
/// page fault costs 2.8-4 us, and the system allocator (glibc) gives large freed buffers
/// back to the system and maps fresh ones, each page faulted in again: a photo's process
/// faulted about 7,500 (`fit2d`) to 44,000 (`reconstruct`) times. mimalloc commits its
/// arenas in large steps and keeps freed memory for reuse; the same processes fault about
/// 800 times (39,700 for `reconstruct` with `MIMALLOC_ARENA_EAGER_COMMIT=0`). docs/performance.md
/// has the timings and the memory it costs.
#[cfg(feature = "mimalloc")]
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

mod args;
mod batch;
mod checks;
mod data_cmd;
mod demo_cmd;
mod detect_cmd;
mod eval_cmd;
mod fit_cmd;
mod mask_cmd;
mod model_cmd;
mod net_cmd;
mod photos3d_cmd;
mod predict_cmd;
mod reconstruct_cmd;
mod render_cmd;
mod serve_cmd;
mod synth_cmd;
mod train_cmd;
mod video_cmd;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// wildhand: 3D hand shape and pose from one RGB image (Boukhayma, de Bem and Torr, CVPR 2019).
#[derive(Parser)]
#[command(name = "wildhand", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The main job: every hand in a photo (or a folder of photos), each with its mesh, its
    /// place in the camera's frame, and pictures (hands.json, hand_K.obj/.glb, overlay.png,
    /// views.png).
    Reconstruct(reconstruct_cmd::ReconstructArgs),
    /// The photo job over HTTP: POST a JPEG or PNG to /v1/reconstruct and get hands.json's
    /// scene back; a bounded queue (503 when full), limits, /healthz, /readyz, /metrics, and
    /// a drain on SIGTERM.
    Serve(serve_cmd::ServeArgs),
    /// Hands through a clip (or a folder of frames): tracked from frame to frame, smoothed
    /// and fitted from the frame before (frames.jsonl, overlay.mp4, an animated hand_K.glb
    /// per hand).
    Video(video_cmd::VideoArgs),
    /// Make a test clip with a known answer: an annotated photo seen through a window that
    /// pans and zooms along a smooth path (the clip, and truth.jsonl with every frame's
    /// keypoints).
    Clip(video_cmd::ClipArgs),
    /// Run the whole pipeline on built-in defaults: pose hands, render synthetic photos of
    /// them, mask them with GrabCut, fit them with the 2D fit, score everything, and draw.
    Demo(demo_cmd::DemoArgs),
    /// Inspect or export a hand model.
    #[command(subcommand)]
    Model(model_cmd::ModelCommand),
    /// Pose the hand model and write its mesh (JSON, OBJ, PLY or GLB).
    Mesh(model_cmd::MeshArgs),
    /// Draw a mesh (from parameters, a mesh JSON or a fit2d / predict output) over an image
    /// or a plain background, optionally with the views from behind and the side.
    Render(render_cmd::RenderArgs),
    /// GrabCut hand masks seeded from 2D keypoints, for one image or a data set.
    Mask(mask_cmd::MaskArgs),
    /// Write the synthetic pre-training data set (images, masks, labels.jsonl).
    Synth(synth_cmd::SynthArgs),
    /// Fit the hand model and a weak-perspective camera to 2D keypoints (the paper's 2D fit).
    Fit2d(fit_cmd::Fit2dArgs),
    /// Data set readers.
    #[command(subcommand)]
    Data(data_cmd::DataCommand),
    /// Write a cropped data set (2.2x keypoint box, 320 px, left hands mirrored).
    Crop(data_cmd::CropArgs),
    /// Score predictions against a data set (metrics.json, curves, PCK plots), or redraw the
    /// paper's curves.
    Eval(eval_cmd::EvalArgs),
    /// The hand detector's models.
    #[command(subcommand)]
    Detector(detect_cmd::DetectorCommand),
    /// Find hands in photos (MediaPipe's palm detector and landmark model, run in Rust):
    /// 21 keypoints per hand as CMU hand_labels JSON.
    Detect(detect_cmd::DetectArgs),
    /// Train the network (pre-training on synthetic data, then end to end), with a
    /// per-step log, checkpoints and exact resume.
    Train(train_cmd::TrainArgs),
    /// Run a trained network on a photo (cropped from keypoints, a box or the whole image)
    /// or on a data set (predictions for `eval`).
    Predict(predict_cmd::PredictArgs),
    /// Write held-out 2D keypoint hands (no images) as the 2D network's training stream
    /// draws them, with the detector's measured noise: a labels.jsonl for fit2d, predict and eval.
    SynthKeypoints(synth_cmd::SynthKeypointsArgs),
    /// The detector's readings of photo-like renders (labels.jsonl): what the keypoint
    /// networks read when a photo's hand is placed, with the truth in the same frame, to
    /// train on beside the stream (`[stream] readings_file`).
    SynthReadings(synth_cmd::SynthReadingsArgs),
    /// The network's weights files and training runs' loss curves.
    #[command(subcommand)]
    Net(net_cmd::NetCommand),
    /// Print speed and accuracy figures.
    #[command(subcommand)]
    Bench(BenchCommand),
}

#[derive(Subcommand)]
enum BenchCommand {
    /// The 2D fit on synthetic keypoints: errors, right-basin share and fits per second for
    /// several hypothesis counts.
    Fit2d(fit_cmd::BenchFit2dArgs),
    /// The encoder's train step and inference times (compare with
    /// scripts/bench_torch_resnet.py on the same machine).
    Net(train_cmd::BenchNetArgs),
    /// The hand detector's keypoint errors on photo-like renders with known keypoints and on
    /// annotated photos, and the noise model they give (the 2D network trains on it).
    DetectorNoise(detect_cmd::BenchNoiseArgs),
    /// The detector's speed: median milliseconds of the palm model, the landmark model and a
    /// whole photo, on 1 and 2 threads (scripts/bench_detect_litert.py sets them beside
    /// Google's runtime on the same machine).
    Detector(detect_cmd::BenchDetectorArgs),
    /// The 2D-input network (shipped, or a run) on held-out streamed hands: 3D errors and
    /// the time per hand.
    Net2d(net_cmd::BenchNet2dArgs),
    /// The whole photo path in 3D on photo-like renders with known 3D (both sides), per
    /// solver, beside the landmark model's own world landmarks: detection and side rates,
    /// root-aligned error in the camera's frame, PA-MPJPE, PA-MPVPE, F-scores, depth order.
    Photos3d(photos3d_cmd::BenchPhotos3dArgs),
    /// The server under load on the loopback address: throughput and p50/p99 latency at 1x,
    /// 2x and 4x its capacity beside the photo function alone, then bad clients.
    Serve(serve_cmd::BenchServeArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Reconstruct(a) => reconstruct_cmd::run(a),
        Command::Serve(a) => serve_cmd::serve(a),
        Command::Demo(a) => demo_cmd::demo(a),
        Command::Video(a) => video_cmd::video(a),
        Command::Clip(a) => video_cmd::clip(a),
        Command::Model(c) => model_cmd::model(c),
        Command::Mesh(a) => model_cmd::mesh(a),
        Command::Fit2d(a) => fit_cmd::fit2d(a),
        Command::Render(a) => render_cmd::render(a),
        Command::Synth(a) => synth_cmd::synth(a),
        Command::Mask(a) => mask_cmd::mask(a),
        Command::Data(c) => data_cmd::data(c),
        Command::Crop(a) => data_cmd::crop(a),
        Command::Eval(a) => eval_cmd::eval(a),
        Command::Train(a) => train_cmd::run(a),
        Command::Detector(detect_cmd::DetectorCommand::Fetch(a)) => detect_cmd::fetch(a),
        Command::Detect(a) => detect_cmd::detect(a),
        Command::Predict(a) => predict_cmd::run(a),
        Command::Bench(BenchCommand::Fit2d(a)) => fit_cmd::bench_fit2d(a),
        Command::Bench(BenchCommand::Net(a)) => train_cmd::bench_net(a),
        Command::Bench(BenchCommand::DetectorNoise(a)) => detect_cmd::bench_noise(a),
        Command::Bench(BenchCommand::Detector(a)) => detect_cmd::bench_detector(a),
        Command::Bench(BenchCommand::Net2d(a)) => net_cmd::bench_net2d(a),
        Command::Bench(BenchCommand::Photos3d(a)) => photos3d_cmd::bench_photos3d(a),
        Command::Bench(BenchCommand::Serve(a)) => serve_cmd::bench_serve(a),
        Command::SynthKeypoints(a) => synth_cmd::synth_keypoints(a),
        Command::SynthReadings(a) => synth_cmd::synth_readings(a),
        Command::Net(net_cmd::NetCommand::Export(a)) => net_cmd::export(a),
        Command::Net(net_cmd::NetCommand::Plot(a)) => net_cmd::plot(a),
        Command::Net(net_cmd::NetCommand::TrainSide(a)) => net_cmd::train_side(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}{}", format!("{e:#}").replace('\n', " "), hint(&e));
            ExitCode::FAILURE
        }
    }
}

/// What the command line adds to a library error that names no flag or command: how to
/// fetch missing detector models, and the flag that gives a wheel by hand.
fn hint(e: &anyhow::Error) -> &'static str {
    use wildhand_detect::Error as D;
    let detect = e.chain().find_map(|c| {
        c.downcast_ref::<D>().or_else(|| match c.downcast_ref::<wildhand_pipeline::Error>() {
            Some(wildhand_pipeline::Error::Detect(d)) => Some(d),
            _ => match c.downcast_ref::<wildhand_video::Error>() {
                Some(wildhand_video::Error::Detect(d)) => Some(d),
                _ => None,
            },
        })
    });
    match detect {
        Some(D::ModelMissing { .. }) => " (run `wildhand detector fetch`)",
        Some(D::Pip { .. } | D::Fetch { .. }) => " (--wheel FILE)",
        _ => "",
    }
}
