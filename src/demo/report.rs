//! The demo's `index.html`: scans beside their registrations, UV maps, loss curves, the
//! GAN's samples, heads, the animation strip and the inversions, with the numbers of
//! `summary.json` as tables. Links are relative, so
//! the folder can be moved or served as it is.

use std::fmt::Write as _;
use std::path::Path;

use super::DemoSummary;

/// Write `out/index.html` for `summary`; returns every file it links (relative to `out`),
/// `index.html` and `summary.json` included. Errors if a linked file is missing.
pub fn write_index(out: &Path, summary: &DemoSummary) -> anyhow::Result<Vec<String>> {
    let mut files = Vec::new();
    let mut link = |rel: String| -> anyhow::Result<String> {
        anyhow::ensure!(out.join(&rel).is_file(), "{}: missing from the report", rel);
        files.push(rel.clone());
        Ok(rel)
    };
    let mut h = String::new();
    h += "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
          <title>headcraft demo</title><style>\
          body{font-family:sans-serif;margin:2em;max-width:1200px}\
          img{max-width:100%;border:1px solid #ccc}\
          table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:4px 8px;text-align:right}\
          .row{display:flex;gap:1em;align-items:flex-start}.row>div{flex:1}\
          img.px{image-rendering:pixelated;width:100%}\
          </style></head><body>\n<h1>headcraft demo</h1>\n";
    let st = &summary.settings;
    writeln!(
        h,
        "<p>{:?} profile: {} synthetic subjects, {} + {} registration iterations, \
         {}² UV maps, StyleGAN2 on {}² training samples ({} kimg). {:.0} s in all.</p>",
        st.profile,
        st.subjects,
        st.stage1_iterations,
        st.stage2_iterations,
        st.map_resolution,
        st.gan_resolution,
        st.gan_kimg,
        summary.seconds
    )?;

    h += "<h2>Registration</h2>\n<p>Mean distances to the ground-truth displaced head \
          (mm, FLAME scale): accuracy (registered template → truth) / completeness (truth → \
          registered template).</p>\n<table><tr><th>scan</th>\
          <th>status</th><th>seconds</th><th>initial</th><th>stage 1</th><th>stage 2</th>\
          <th>flipped faces</th></tr>\n";
    let mm = |v: Option<crate::pipeline::register::StageError>| {
        v.map_or("–".into(), |v| v.brief().replace('/', " / "))
    };
    for s in &summary.registration.scans {
        let e = s.error_mm;
        writeln!(
            h,
            "<tr><td>{}/{}</td><td>{}</td><td>{:.1}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            s.subject,
            s.expression,
            s.status,
            s.seconds,
            mm(e.map(|e| e.initial)),
            mm(e.and_then(|e| e.stage1)),
            mm(e.and_then(|e| e.stage2)),
            s.flipped_face_fraction
                .map_or("–".into(), |f| format!("{:.3}%", 100.0 * f)),
        )?;
    }
    h += "</table>\n";
    for s in &summary.registration.scans {
        let id = format!("{}/{}", s.subject, s.expression);
        writeln!(h, "<h3>{id}</h3>\n<div class=\"row\">")?;
        let figures = [
            (format!("data/{id}/preview.png"), "scan (front, side)"),
            (
                format!("registrations/{id}/renders.png"),
                "template (top) and registration (bottom)",
            ),
            (
                format!("registrations/{id}/offset_map_preview.png"),
                "UV offset map (face half left, scalp half right)",
            ),
            (
                format!("registrations/{id}/loss.png"),
                "loss terms over both stages (log scale)",
            ),
        ];
        for (rel, caption) in figures {
            let rel = link(rel)?;
            writeln!(
                h,
                "<div><img src=\"{rel}\" alt=\"{caption}\"><br>{caption}</div>"
            )?;
        }
        h += "</div>\n";
    }

    let g = &summary.gan;
    writeln!(
        h,
        "<h2>StyleGAN2</h2>\n<p>{} training maps of 6×{}², {} steps in {:.0} s; final \
         losses G {:.3}, D {:.3}.</p>",
        g.maps, g.resolution, g.steps, g.seconds, g.g_loss, g.d_loss
    )?;
    let grid = link("samples/preview.png".into())?;
    writeln!(
        h,
        "<p><img class=\"px\" style=\"width:25%\" src=\"{grid}\" alt=\"generated maps\"><br>maps sampled from the \
         trained generator</p>"
    )?;
    h += "<h2>Detailed heads on random identities</h2>\n<div class=\"row\">";
    for i in 0..summary.settings.samples.min(4) {
        let rel = link(format!("heads/sample-{i:05}/preview.png"))?;
        writeln!(
            h,
            "<div><img src=\"{rel}\" alt=\"head {i}\"><br>GAN map {i}</div>"
        )?;
    }
    h += "</div>\n<div class=\"row\">";
    for i in 0..summary.settings.samples.min(4) {
        let rel = link(format!("pca_heads/sample-{i:05}/preview.png"))?;
        writeln!(
            h,
            "<div><img src=\"{rel}\" alt=\"PCA head {i}\"><br>PCA map {i}</div>"
        )?;
    }
    h += "</div>\n";
    let a = &summary.animation;
    writeln!(
        h,
        "<h2>Animation</h2>\n<p>GAN head {} ({} dense vertices) through {} frames of a \
         generated expression sequence; the detail, built on the neutral head, is carried \
         by every frame's pose. Frames: <code>animation/frame-NNNN.ply</code>.</p>",
        a.sample, a.dense_vertices, a.frames
    )?;
    let strip = link("animation/strip.png".into())?;
    writeln!(
        h,
        "<p><img src=\"{strip}\" alt=\"animation strip\"><br>front views, one per frame</p>"
    )?;
    let u = &summary.inversion.uv;
    writeln!(
        h,
        "<h2>Inversion</h2>\n<h3>UV route</h3>\n<p>The held-out map <code>{}</code> (a held-out scan, registered) seen on \
         {:.0}% of its texels (seeded at random, every channel), completed by projecting it \
         into the generator ({} steps, W, noise maps optimised).</p>",
        u.target,
        100.0 * u.observed_fraction,
        u.steps
    )?;
    let cmp = link("inversion/uv/comparison.png".into())?;
    let render = link("inversion/uv/render.png".into())?;
    let loss = link("inversion/uv/loss.png".into())?;
    writeln!(
        h,
        "<div class=\"row\"><div><img class=\"px\" src=\"{cmp}\" alt=\"observed, completed, truth, mean\">\
         <br>rows: observed texels (black: unseen), completed, the full map, the mean map; \
         one column per channel</div><div><img src=\"{render}\" alt=\"completed head\"><br>\
         the completed map on the coarse head (front, side, back)</div><div><img \
         src=\"{loss}\" alt=\"inversion loss\"><br>objective per step (log scale)</div></div>"
    )?;
    writeln!(
        h,
        "<table><tr><th>MSE (working units²)</th><th>observed</th><th>unobserved</th>\
         <th>all</th></tr>\n<tr><td>completed</td><td>{:.3e}</td><td>{:.3e}</td><td>{:.3e}</td></tr>\n\
         <tr><td>mean map</td><td>{:.3e}</td><td>{:.3e}</td><td>{:.3e}</td></tr></table>",
        u.error_observed,
        u.error_unobserved,
        u.error_all,
        u.mean_map_observed,
        u.mean_map_unobserved,
        u.mean_map_all
    )?;
    if let Some(p) = &summary.inversion.points {
        writeln!(
            h,
            "<h3>3D route</h3>\n<p>The front half of the held-out scan <code>{}</code> ({} \
             points) fitted by the generator's head on that subject's coarse head ({} steps, \
             point-to-surface + W prior).</p>",
            p.scan, p.observed_points, p.steps
        )?;
        h += "<div class=\"row\">";
        for (rel, caption) in [
            (
                "inversion/points_inputs/observed.png",
                "observed: the scan's front half",
            ),
            ("inversion/points/render.png", "completed head"),
            (
                "inversion/points_inputs/truth.png",
                "ground truth (displaced head)",
            ),
            (
                "inversion/points/loss.png",
                "objective per step (log scale)",
            ),
        ] {
            let rel = link(rel.into())?;
            writeln!(
                h,
                "<div><img src=\"{rel}\" alt=\"{caption}\"><br>{caption}</div>"
            )?;
        }
        writeln!(
            h,
            "</div>\n<table><tr><th>mean distance (mm)</th><th>start (w_avg / bare head)</th>\
             <th>fitted</th></tr>\n<tr><td>observed points → head</td><td>{:.3}</td>\
             <td>{:.3}</td></tr>\n<tr><td>ground truth → head</td><td>{:.3}</td><td>{:.3}</td>\
             </tr></table>",
            p.observed_start_mm, p.observed_mm, p.truth_bare_mm, p.truth_mm
        )?;
    }
    h += "<h2>Evaluation</h2>\n<p>Against held-out synthetic scans (their \
          ground-truth displaced heads); PointFlow's definitions, clouds in the reference \
          set's unit sphere.</p>\n<table><tr><th>method</th><th>MMD-CD ↓</th>\
          <th>COV % ↑</th><th>1-NNA % (50 best)</th><th>JSD ↓</th></tr>\n";
    if let Some(rows) = summary.metrics.as_object() {
        for (method, m) in rows {
            let f = |k: &str| m[k].as_f64().unwrap_or(f64::NAN);
            writeln!(
                h,
                "<tr><td>{method}</td><td>{:.3e}</td><td>{:.1}</td><td>{:.1}</td><td>{:.3}</td></tr>",
                f("mmd"),
                f("cov"),
                f("nna"),
                f("jsd")
            )?;
        }
    }
    h += "</table>\n";
    let fig = link("eval/metrics.png".into())?;
    writeln!(h, "<p><img src=\"{fig}\" alt=\"metrics\"></p>")?;
    writeln!(
        h,
        "<h2>Stages</h2>\n<ol>{}</ol>\n<p>Numbers: <a href=\"summary.json\">summary.json</a>.\
         </p>\n</body></html>",
        summary
            .stages_run
            .iter()
            .map(|s| format!("<li>{s}</li>"))
            .collect::<String>()
    )?;
    hc_geom::io::write_atomic(out.join("index.html"), h.as_bytes())?;
    files.push("index.html".into());
    files.push("summary.json".into());
    Ok(files)
}
