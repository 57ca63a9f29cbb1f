//! Map files: PGM and PNG images, and ROS map_server YAML.
//!
//! Pixels become cells with map_server's trinary rule: with
//! p = (255 - pixel) / 255 (or pixel / 255 when `negate`), a cell is
//! occupied when p > occupied_thresh, free when p < free_thresh, and
//! unknown otherwise; a pixel that is not fully opaque is unknown. The
//! image's top row is the map's highest y.

use std::path::{Path, PathBuf};

use yaml_rust2::{Yaml, YamlLoader};

use crate::error::{Error, Result};
use crate::grid::map::{Map, FREE, OCCUPIED, UNKNOWN};

/// How pixels turn into cells; the defaults are map_server's.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageParams {
    pub resolution: f64,
    pub origin: [f64; 3],
    pub negate: bool,
    pub occupied_thresh: f64,
    pub free_thresh: f64,
}

impl Default for ImageParams {
    fn default() -> Self {
        ImageParams {
            resolution: 0.5,
            origin: [0.0; 3],
            negate: false,
            occupied_thresh: 0.65,
            free_thresh: 0.196,
        }
    }
}

/// A decoded greyscale image: `width * height` pixels, top row first, and
/// an alpha value per pixel (255 where the file has no alpha).
struct Gray {
    width: usize,
    height: usize,
    luma: Vec<u8>,
    alpha: Vec<u8>,
}

fn map_err(path: &Path, what: impl std::fmt::Display) -> Error {
    Error::Map(format!("{}: {what}", path.display()))
}

/// Largest map YAML file read, bytes.
pub const MAX_YAML_BYTES: u64 = 1 << 20;
/// Largest map image read, bytes.
pub const MAX_IMAGE_BYTES: u64 = 256 << 20;

/// The bytes of the regular file at `path`, at most `cap` of them. Map
/// files come from others: a FIFO would block forever and a device (or a
/// file that grows) would be read until memory runs out, so anything but a
/// regular file is refused before it is opened.
fn read(path: &Path, cap: u64) -> Result<Vec<u8>> {
    use std::io::Read;
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, &e))?;
    if !meta.is_file() {
        return Err(map_err(
            path,
            "not a regular file (a directory, device or pipe)",
        ));
    }
    let too_big = || {
        map_err(
            path,
            format!(
                "larger than {} MiB, the limit for this kind of map file",
                cap >> 20
            ),
        )
    };
    if meta.len() > cap {
        return Err(too_big());
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(cap + 1).read_to_end(&mut bytes))
        .map_err(|e| Error::io(path, &e))?;
    if bytes.len() as u64 > cap {
        return Err(too_big());
    }
    Ok(bytes)
}

/// Refuses YAML with anchors or aliases: a map file has no use for them,
/// and nested aliases expand exponentially ("billion laughs").
fn refuse_aliases(path: &Path, text: &str) -> Result<()> {
    use yaml_rust2::parser::Parser;
    use yaml_rust2::Event;
    let mut parser = Parser::new_from_str(text);
    loop {
        match parser.next_token() {
            Ok((Event::StreamEnd, _)) => return Ok(()),
            Ok((Event::Alias(_), mark)) => {
                return Err(map_err(
                    path,
                    format!(
                        "YAML aliases are not accepted in map files (line {})",
                        mark.line()
                    ),
                ))
            }
            Ok((Event::Scalar(_, _, anchor, _), _))
            | Ok((Event::SequenceStart(anchor, _), _))
            | Ok((Event::MappingStart(anchor, _), _))
                if anchor != 0 =>
            {
                return Err(map_err(path, "YAML anchors are not accepted in map files"))
            }
            Ok(_) => {}
            Err(e) => return Err(map_err(path, e)),
        }
    }
}

/// Loads a PGM or PNG occupancy image (chosen by content, not extension).
pub fn load_image(path: &Path, params: &ImageParams) -> Result<Map> {
    let bytes = read(path, MAX_IMAGE_BYTES)?;
    let gray = if bytes.starts_with(b"P5") || bytes.starts_with(b"P2") {
        decode_pgm(&bytes).map_err(|m| map_err(path, m))?
    } else if bytes.starts_with(b"\x89PNG") {
        decode_png(&bytes).map_err(|m| map_err(path, m))?
    } else {
        return Err(map_err(path, "not a PGM (P2/P5) or PNG image"));
    };
    image_to_map(&gray, params).map_err(|e| match e {
        Error::Map(m) => map_err(path, m),
        other => other,
    })
}

fn image_to_map(img: &Gray, p: &ImageParams) -> Result<Map> {
    for (name, v) in [
        ("occupied_thresh", p.occupied_thresh),
        ("free_thresh", p.free_thresh),
    ] {
        if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
            return Err(Error::Map(format!("{name} must be in [0, 1], got {v}")));
        }
    }
    if p.free_thresh > p.occupied_thresh {
        return Err(Error::Map(format!(
            "free_thresh ({}) must not exceed occupied_thresh ({})",
            p.free_thresh, p.occupied_thresh
        )));
    }
    let (w, h) = (img.width, img.height);
    let mut grid = vec![UNKNOWN; w * h];
    for row in 0..h {
        let r = h - 1 - row;
        for c in 0..w {
            let i = row * w + c;
            let shade = img.luma[i] as f64 / 255.0;
            let p_occ = if p.negate { shade } else { 1.0 - shade };
            grid[r * w + c] = if img.alpha[i] < 255 {
                UNKNOWN
            } else if p_occ > p.occupied_thresh {
                OCCUPIED
            } else if p_occ < p.free_thresh {
                FREE
            } else {
                UNKNOWN
            };
        }
    }
    Map::new(h, w, grid, p.resolution, p.origin)
}

fn decode_pgm(bytes: &[u8]) -> std::result::Result<Gray, String> {
    let binary = bytes.starts_with(b"P5");
    let mut pos = 2;
    let mut header = [0usize; 3];
    for slot in header.iter_mut() {
        loop {
            while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
                pos += 1;
            }
            if pos < bytes.len() && bytes[pos] == b'#' {
                while pos < bytes.len() && bytes[pos] != b'\n' {
                    pos += 1;
                }
            } else {
                break;
            }
        }
        let start = pos;
        while pos < bytes.len() && bytes[pos].is_ascii_digit() {
            pos += 1;
        }
        *slot = std::str::from_utf8(&bytes[start..pos])
            .ok()
            .and_then(|s| s.parse().ok())
            .ok_or("malformed PGM header")?;
    }
    let [width, height, maxval] = header;
    if width == 0 || height == 0 || !(1..=65535).contains(&maxval) {
        return Err(format!(
            "PGM header has width {width}, height {height}, maxval {maxval}"
        ));
    }
    let n = width
        .checked_mul(height)
        .filter(|&n| n <= crate::grid::map::MAX_CELLS)
        .ok_or("PGM image is too large")?;
    let scale = |v: usize| ((v * 255 + maxval / 2) / maxval) as u8;
    let mut luma = Vec::with_capacity(n);
    if binary {
        pos += 1; // the single whitespace byte after maxval
        let depth = if maxval > 255 { 2 } else { 1 };
        let data = bytes
            .get(pos..pos + n * depth)
            .ok_or("PGM pixel data is truncated")?;
        for px in data.chunks_exact(depth) {
            let v = if depth == 2 {
                (px[0] as usize) << 8 | px[1] as usize
            } else {
                px[0] as usize
            };
            luma.push(scale(v.min(maxval)));
        }
    } else {
        let text = std::str::from_utf8(&bytes[pos..]).map_err(|_| "PGM (P2) body is not text")?;
        for tok in text.split_ascii_whitespace().take(n) {
            let v: usize = tok.parse().map_err(|_| format!("bad PGM value {tok:?}"))?;
            luma.push(scale(v.min(maxval)));
        }
        if luma.len() != n {
            return Err("PGM pixel data is truncated".into());
        }
    }
    Ok(Gray {
        width,
        height,
        luma,
        alpha: vec![255; n],
    })
}

fn decode_png(bytes: &[u8]) -> std::result::Result<Gray, String> {
    let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder.read_info().map_err(|e| e.to_string())?;
    let (width, height) = {
        let info = reader.info();
        (info.width as usize, info.height as usize)
    };
    if width.saturating_mul(height) > crate::grid::map::MAX_CELLS {
        return Err("PNG image is too large".into());
    }
    let size = reader
        .output_buffer_size()
        .ok_or("PNG image is too large")?;
    let mut buf = vec![0; size];
    let frame = reader.next_frame(&mut buf).map_err(|e| e.to_string())?;
    let channels = frame.color_type.samples();
    let data = &buf[..frame.buffer_size()];
    let n = width * height;
    let (mut luma, mut alpha) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for px in data.chunks_exact(channels).take(n) {
        // Colour pixels are averaged, as map_server does.
        let (l, a) = match channels {
            1 => (px[0], 255),
            2 => (px[0], px[1]),
            3 => (
                ((px[0] as u16 + px[1] as u16 + px[2] as u16) / 3) as u8,
                255,
            ),
            _ => (
                ((px[0] as u16 + px[1] as u16 + px[2] as u16) / 3) as u8,
                px[3],
            ),
        };
        luma.push(l);
        alpha.push(a);
    }
    if luma.len() != n {
        return Err("PNG pixel data is truncated".into());
    }
    Ok(Gray {
        width,
        height,
        luma,
        alpha,
    })
}

/// Loads a ROS map_server YAML file and the image it names (relative
/// paths are taken from the YAML file's folder).
pub fn load_ros_yaml(path: &Path) -> Result<Map> {
    let text = String::from_utf8(read(path, MAX_YAML_BYTES)?)
        .map_err(|_| map_err(path, "not UTF-8 text"))?;
    refuse_aliases(path, &text)?;
    let docs = YamlLoader::load_from_str(&text).map_err(|e| map_err(path, e))?;
    let doc = docs
        .first()
        .filter(|d| d.as_hash().is_some())
        .ok_or_else(|| {
            map_err(
                path,
                "expected a YAML mapping with image, resolution, origin",
            )
        })?;
    let number = |key: &str| -> Result<Option<f64>> {
        match &doc[key] {
            Yaml::BadValue => Ok(None),
            Yaml::Real(_) | Yaml::Integer(_) => Ok(doc[key]
                .as_f64()
                .or_else(|| doc[key].as_i64().map(|v| v as f64))),
            other => Err(map_err(
                path,
                format!("{key} must be a number, got {other:?}"),
            )),
        }
    };
    let required = |key: &str| -> Result<f64> {
        number(key)?.ok_or_else(|| map_err(path, format!("missing required key {key:?}")))
    };
    let image = doc["image"]
        .as_str()
        .ok_or_else(|| map_err(path, "missing required key \"image\" (a file name)"))?;
    if let Some(mode) = doc["mode"].as_str() {
        if mode != "trinary" {
            return Err(map_err(
                path,
                format!("mode {mode:?} is not supported; only \"trinary\" maps are"),
            ));
        }
    }
    let origin = match &doc["origin"] {
        Yaml::Array(items) if items.len() == 3 => {
            let mut o = [0.0; 3];
            for (slot, item) in o.iter_mut().zip(items) {
                *slot = item
                    .as_f64()
                    .or_else(|| item.as_i64().map(|v| v as f64))
                    .ok_or_else(|| map_err(path, "origin must be [x, y, yaw] numbers"))?;
            }
            o
        }
        _ => {
            return Err(map_err(
                path,
                "missing or malformed \"origin\": expected [x, y, yaw]",
            ))
        }
    };
    let negate = match &doc["negate"] {
        Yaml::BadValue => false,
        Yaml::Integer(v) => *v != 0,
        Yaml::Boolean(b) => *b,
        other => {
            return Err(map_err(
                path,
                format!("negate must be 0 or 1, got {other:?}"),
            ))
        }
    };
    let defaults = ImageParams::default();
    let params = ImageParams {
        resolution: required("resolution")?,
        origin,
        negate,
        occupied_thresh: number("occupied_thresh")?.unwrap_or(defaults.occupied_thresh),
        free_thresh: number("free_thresh")?.unwrap_or(defaults.free_thresh),
    };
    let mut image_path = PathBuf::from(image);
    if image_path.is_relative() {
        image_path = path.parent().unwrap_or(Path::new(".")).join(image_path);
    }
    load_image(&image_path, &params)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("robocover-mapio-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    #[test]
    fn pgm_and_yaml_follow_map_server() {
        // 3 x 2 image, top row first: white (free), black (occupied), grey (unknown).
        let mut pgm = b"P5\n# comment\n3 2\n255\n".to_vec();
        pgm.extend_from_slice(&[254, 0, 205, 0, 254, 254]);
        let img = tmp("m.pgm");
        std::fs::write(&img, &pgm).unwrap();
        let yaml = tmp("m.yaml");
        std::fs::write(
            &yaml,
            "image: m.pgm\nresolution: 0.25\norigin: [-1.0, 2, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
        )
        .unwrap();
        let m = load_ros_yaml(&yaml).unwrap();
        assert_eq!((m.rows(), m.cols(), m.resolution()), (2, 3, 0.25));
        assert_eq!(m.origin(), [-1.0, 2.0, 0.0]);
        // Row 0 is the image's bottom row.
        assert_eq!(m.grid(), &[OCCUPIED, FREE, FREE, FREE, OCCUPIED, UNKNOWN]);
    }

    #[test]
    fn bad_files_say_why() {
        let missing = load_ros_yaml(Path::new("/nonexistent/map.yaml")).unwrap_err();
        assert!(matches!(
            missing,
            Error::Io {
                not_found: true,
                ..
            }
        ));
        let yaml = tmp("bad.yaml");
        std::fs::write(&yaml, "image: m.pgm\norigin: [0, 0, 0]\n").unwrap();
        assert!(load_ros_yaml(&yaml)
            .unwrap_err()
            .to_string()
            .contains("resolution"));
        let junk = tmp("junk.png");
        std::fs::write(&junk, b"hello").unwrap();
        assert!(load_image(&junk, &ImageParams::default()).is_err());
    }
}
