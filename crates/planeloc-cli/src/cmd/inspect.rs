//! `planeloc inspect DATASET`: what `map build` and `localize` would read from a dataset
//! folder or a ROS 2 bag. For a bag: every topic with its type, message count, first image
//! encoding and frame, the TF edges, and which topics are taken by default (or why none can
//! be); for a folder: its layout's frames, camera and ground-truth coverage.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use planeloc_io::rosbag::{BagDataset, list_topics};

use super::source::{BagArgs, DatasetArgs, FrameSource};

#[derive(Debug, Args)]
pub struct InspectArgs {
    /// Dataset folder or ROS 2 bag (.mcap).
    dataset: PathBuf,
    #[command(flatten)]
    bag: BagArgs,
}

pub fn run(args: InspectArgs) -> Result<()> {
    let is_bag = args.dataset.is_file();
    if is_bag {
        print_topics(&args)?;
    }
    let input = DatasetArgs {
        dataset: args.dataset.clone(),
        source: None,
        detections: None,
        descriptor_model: None,
        bag: args.bag.clone(),
    };
    match FrameSource::open(&input) {
        Ok(source) => print_frames(&source),
        Err(e) if is_bag => println!("\nnot readable with these topics: {e:#}"),
        Err(e) => return Err(e),
    }
    Ok(())
}

fn print_topics(args: &InspectArgs) -> Result<()> {
    let (topics, edges) = list_topics(&args.dataset)?;
    let width = topics
        .iter()
        .map(|t| t.topic.len())
        .max()
        .unwrap_or(5)
        .max(5);
    println!("{}: {} topics", args.dataset.display(), topics.len());
    println!("  {:width$}  {:>8}  type", "topic", "messages");
    for t in &topics {
        let mut extra = Vec::new();
        extra.extend(t.image_encoding.as_deref().map(|e| format!("encoding {e}")));
        extra.extend(t.frame_id.as_deref().map(|f| format!("frame {f}")));
        let extra = if extra.is_empty() {
            String::new()
        } else {
            format!(" ({})", extra.join(", "))
        };
        println!(
            "  {:width$}  {:>8}  {}{extra}",
            t.topic, t.messages, t.type_name
        );
    }
    if !edges.is_empty() {
        println!("TF edges (parent → child):");
        for e in &edges {
            let kind = if e.is_static {
                "static".to_string()
            } else {
                format!("{} transforms", e.transforms)
            };
            println!("  {} → {} ({kind})", e.parent, e.child);
        }
    }
    Ok(())
}

fn print_frames(source: &FrameSource) {
    let camera = source.camera();
    let with_truth = (0..source.len())
        .filter(|&i| source.groundtruth(i).is_some())
        .count();
    println!(
        "\n{} frames, camera {}×{} fx {:.2} fy {:.2} cx {:.2} cy {:.2}, ground truth for {with_truth}",
        source.len(),
        camera.width,
        camera.height,
        camera.fx,
        camera.fy,
        camera.cx,
        camera.cy
    );
    if let Some(bag) = source.bag() {
        print_bag_choice(bag);
    }
    if let (Some(first), Some(last)) = (
        source.timestamp(0),
        source
            .len()
            .checked_sub(1)
            .and_then(|i| source.timestamp(i)),
    ) {
        println!(
            "time stamps {first:.6} .. {last:.6} ({:.1} s)",
            last - first
        );
    }
}

fn print_bag_choice(bag: &BagDataset) {
    let (colour, depth) = bag.image_topics();
    println!(
        "read: colour {colour}, depth {depth}, poses {}",
        bag.pose_source().unwrap_or("none")
    );
}
