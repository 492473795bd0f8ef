//! MP4 (H.264) video of an export, what people put in slides: frames encoded with OpenH264
//! (built from its bundled source) and muxed into an `avc1` track with the `mp4` crate, at
//! the export's size and frame rate. Written whole or not at all (the temporary file is
//! renamed over the target at the end, like every file here).

use std::io::BufWriter;
use std::path::Path;

use mp4::{AvcConfig, Bytes, MediaConfig, Mp4Config, Mp4Sample, Mp4Writer, TrackConfig, TrackType};
use openh264::OpenH264API;
use openh264::encoder::{
    BitRate, Encoder, EncoderConfig, FrameRate, FrameType, IntraFramePeriod, RateControlMode,
};
use openh264::formats::{RgbaSliceU8, YUVBuffer};

use super::{AtomicFile, ReportError};

/// Ticks per second of the video track.
const TIMESCALE: u32 = 90_000;

/// An MP4 being written.
pub struct Mp4Stream {
    file: Option<AtomicFile>,
    writer: Option<Mp4Writer<BufWriter<std::fs::File>>>,
    encoder: Encoder,
    /// The frame being encoded, converted to I420.
    yuv: YUVBuffer,
    size: [u32; 2],
    /// Ticks per frame.
    duration: u32,
    frames: u64,
    /// Samples encoded before the track could be added (it needs the first SPS and PPS).
    pending: Vec<(Vec<u8>, bool)>,
    track_added: bool,
}

impl std::fmt::Debug for Mp4Stream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mp4Stream")
            .field("size", &self.size)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

/// Why an MP4 could not be written.
fn err(path: &Path, what: impl std::fmt::Display) -> ReportError {
    ReportError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(what.to_string()),
    }
}

/// The NAL units of an Annex-B byte stream (start codes `00 00 01` or `00 00 00 01`).
fn nal_units(stream: &[u8]) -> Vec<&[u8]> {
    let mut starts = Vec::new();
    let mut i = 0;
    while i + 3 <= stream.len() {
        if stream[i] == 0 && stream[i + 1] == 0 && stream[i + 2] == 1 {
            starts.push(i + 3);
            i += 3;
        } else {
            i += 1;
        }
    }
    let mut out = Vec::with_capacity(starts.len());
    for (k, &s) in starts.iter().enumerate() {
        let mut e = starts.get(k + 1).map_or(stream.len(), |&n| n - 3);
        // A four-byte start code leaves its leading zero at the end of the unit before.
        while e > s && stream[e - 1] == 0 && k + 1 < starts.len() {
            e -= 1;
        }
        if e > s {
            out.push(&stream[s..e]);
        }
    }
    out
}

impl Mp4Stream {
    /// Starts `path` for frames of `size` px (even width and height) at `fps` frames/s.
    pub fn create(path: &Path, size: [u32; 2], fps: f64) -> Result<Self, ReportError> {
        if !size[0].is_multiple_of(2) || !size[1].is_multiple_of(2) {
            return Err(err(
                path,
                format!(
                    "H.264 needs an even width and height, {}x{} given",
                    size[0], size[1]
                ),
            ));
        }
        let file = AtomicFile::create(path)?;
        let fps_i = fps.round().max(1.0) as u32;
        // Sharp lines and text: a generous bit rate for the size (≈ 0.1 bit per pixel and
        // frame), a key frame every two seconds.
        let bps = (0.1 * size[0] as f64 * size[1] as f64 * fps).clamp(2e5, 4e7) as u32;
        // No skipped frames: every frame of the export is in the video.
        let config = EncoderConfig::new()
            .bitrate(BitRate::from_bps(bps))
            .max_frame_rate(FrameRate::from_hz(fps as f32))
            .rate_control_mode(RateControlMode::Off)
            .skip_frames(false)
            .num_threads(1)
            .intra_frame_period(IntraFramePeriod::from_num_frames(2 * fps_i));
        let encoder = Encoder::with_api_config(OpenH264API::from_source(), config)
            .map_err(|e| err(path, format!("cannot start the H.264 encoder: {e}")))?;
        Ok(Self {
            file: Some(file),
            writer: None,
            encoder,
            yuv: YUVBuffer::new(size[0] as usize, size[1] as usize),
            size,
            duration: (TIMESCALE as f64 / fps).round().max(1.0) as u32,
            frames: 0,
            pending: Vec::new(),
            track_added: false,
        })
    }

    fn path(&self) -> std::path::PathBuf {
        self.file
            .as_ref()
            .map(|f| f.path().to_path_buf())
            .unwrap_or_default()
    }

    /// Encodes one frame, `rgba` rows top to bottom.
    pub fn push(&mut self, rgba: &[u8]) -> Result<(), ReportError> {
        let path = self.path();
        let (w, h) = (self.size[0] as usize, self.size[1] as usize);
        if rgba.len() != w * h * 4 {
            return Err(err(&path, "a frame of the wrong size"));
        }
        // The contiguous-RGBA path (the per-pixel one runs a software fused multiply-add on
        // every channel: 40 times slower).
        self.yuv.read_rgba8(RgbaSliceU8::new(rgba, (w, h)));
        let bs = self
            .encoder
            .encode(&self.yuv)
            .map_err(|e| err(&path, format!("H.264 encoding failed: {e}")))?;
        let key = matches!(bs.frame_type(), FrameType::IDR | FrameType::I);
        let stream = bs.to_vec();
        let (mut sps, mut pps) = (None, None);
        // The sample: every NAL unit but the parameter sets, each with a 4-byte length.
        let mut avcc = Vec::with_capacity(stream.len());
        for nal in nal_units(&stream) {
            match nal[0] & 0x1f {
                7 => sps = Some(nal.to_vec()),
                8 => pps = Some(nal.to_vec()),
                _ => {
                    avcc.extend_from_slice(&(nal.len() as u32).to_be_bytes());
                    avcc.extend_from_slice(nal);
                }
            }
        }
        if !self.track_added {
            let (Some(sps), Some(pps)) = (sps, pps) else {
                self.pending.push((avcc, key));
                return Ok(());
            };
            self.start(&sps, &pps)?;
            for (s, k) in std::mem::take(&mut self.pending) {
                self.sample(s, k)?;
            }
        }
        self.sample(avcc, key)
    }

    /// Writes the header and adds the video track.
    fn start(&mut self, sps: &[u8], pps: &[u8]) -> Result<(), ReportError> {
        let path = self.path();
        let Some(file) = self.file.as_mut() else {
            return Err(err(&path, "already finished"));
        };
        let out = file.reopen_for_writing().map_err(|e| err(&path, e))?;
        let brands = ["isom", "iso2", "avc1", "mp41"];
        let config = Mp4Config {
            major_brand: "isom".parse().map_err(|e| err(&path, e))?,
            minor_version: 512,
            compatible_brands: brands
                .iter()
                .map(|b| b.parse())
                .collect::<Result<_, _>>()
                .map_err(|e| err(&path, e))?,
            timescale: 1000,
        };
        let mut writer = Mp4Writer::write_start(out, &config).map_err(|e| err(&path, e))?;
        writer
            .add_track(&TrackConfig {
                track_type: TrackType::Video,
                timescale: TIMESCALE,
                language: "und".into(),
                media_conf: MediaConfig::AvcConfig(AvcConfig {
                    width: self.size[0] as u16,
                    height: self.size[1] as u16,
                    seq_param_set: sps.to_vec(),
                    pic_param_set: pps.to_vec(),
                }),
            })
            .map_err(|e| err(&path, e))?;
        self.writer = Some(writer);
        self.track_added = true;
        Ok(())
    }

    fn sample(&mut self, avcc: Vec<u8>, key: bool) -> Result<(), ReportError> {
        let path = self.path();
        let Some(w) = self.writer.as_mut() else {
            return Err(err(&path, "no video track"));
        };
        w.write_sample(
            1,
            &Mp4Sample {
                start_time: self.frames * self.duration as u64,
                duration: self.duration,
                rendering_offset: 0,
                is_sync: key,
                bytes: Bytes::from(avcc),
            },
        )
        .map_err(|e| err(&path, e))?;
        self.frames += 1;
        Ok(())
    }

    /// Frames written so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Finishes the file and renames it over its target.
    pub fn finish(mut self) -> Result<(), ReportError> {
        let path = self.path();
        let Some(mut w) = self.writer.take() else {
            return Err(err(&path, "no frame was encoded"));
        };
        w.write_end().map_err(|e| err(&path, e))?;
        let mut out = w.into_writer();
        std::io::Write::flush(&mut out).map_err(|e| err(&path, e))?;
        drop(out);
        match self.file.take() {
            Some(f) => f.commit(false),
            None => Err(err(&path, "already finished")),
        }
    }
}
