//! Plots without a font: a separate test binary, so that no test in this process has registered
//! a font (fonts are process-wide), and any text drawn by mistake fails here.

use mvlift::report::{
    per_joint_size, skeleton_figure_size, MetricRecord, Plotter, SkeletonFrame, Split,
    LOSS_CURVES_SIZE,
};

fn png_size(path: &std::path::Path) -> (u32, u32) {
    let mut reader = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert!(
        buf.chunks(3).filter(|p| p.iter().all(|&c| c < 128)).count() > 100,
        "{} is blank",
        path.display()
    );
    (info.width, info.height)
}

#[test]
fn plots_without_a_font_still_draw() {
    let dir = std::env::temp_dir().join(format!("mvlift-report-nofont-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = Plotter::without_text();
    assert!(!p.has_text());

    let recs: Vec<MetricRecord> = (0..12)
        .map(|i| {
            let (epoch, split) = (i / 4, if i % 4 == 3 { Split::Val } else { Split::Train });
            MetricRecord {
                epoch,
                step: i as u64,
                split,
                l: Some(100.0 / (i + 1) as f64),
                l_m: Some(10.0 / (i + 1) as f64),
                val_mpjpe: Some(200.0 - 10.0 * i as f64),
                ..Default::default()
            }
        })
        .collect();
    p.loss_curves(dir.join("l.png"), &[("weak", &recs)]).unwrap();
    assert_eq!(png_size(&dir.join("l.png")), LOSS_CURVES_SIZE);

    let names: Vec<String> = (0..5).map(|i| format!("j{i}")).collect();
    let a = [Some(10.0), Some(20.0), None, Some(40.0), Some(50.0)];
    let b = [Some(12.0), Some(18.0), Some(30.0), None, Some(45.0)];
    p.per_joint_errors(dir.join("j.png"), &names, &[("strong", &a), ("weak", &b)]).unwrap();
    assert_eq!(png_size(&dir.join("j.png")), per_joint_size(5, 2));

    let truth: Vec<f32> =
        (0..4).flat_map(|k| [100.0 * k as f32, -200.0 * k as f32, 50.0]).collect();
    let pred: Vec<f32> = truth.iter().map(|v| v + 30.0).collect();
    let frame = SkeletonFrame { title: "f".into(), pred, truth, truth_w: vec![1.0; 4] };
    p.skeletons(dir.join("s.png"), &[frame], &[(0, 1), (1, 2), (2, 3)]).unwrap();
    assert_eq!(png_size(&dir.join("s.png")), skeleton_figure_size(1));
    std::fs::remove_dir_all(&dir).unwrap();
}
