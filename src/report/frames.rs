//! The export's per-frame log, `frames.csv`: a row per written frame (its number, simulated
//! time, each rotor's speed, the first orbit node's amplitude, the bolted joint's secant
//! stiffness and stage, the exaggeration and the critical speed being crossed), so that a
//! video can be synchronised with the data. Written whole at the end (temporary file and
//! rename), also when the export stops early: then its last line says why.

use std::io::Write;
use std::path::Path;

use super::{AtomicFile, ReportError, comment_text};
use crate::model::Model;
use crate::scene::FrameFacts;

/// The log being written.
#[derive(Debug)]
pub struct FrameLog {
    file: AtomicFile,
}

impl FrameLog {
    /// Starts `path` with its header; `node` names the amplitude's node.
    pub fn create(path: &Path, model: &Model, node: &str) -> Result<Self, ReportError> {
        let mut file = AtomicFile::create(path)?;
        let mut head = format!(
            "# rotorscope {}: per-frame log of an export of {}\n# amplitude_um: largest \
             radius of {node}'s orbit over the trail shown; joint_stage 1 below the joint's \
             angle phi0, 2 above; crossing: the critical speed whose band holds the speed \
             (the banner's number), empty otherwise\nframe,t_s",
            env!("CARGO_PKG_VERSION"),
            comment_text(&model.name)
        );
        for r in &model.rotors {
            head.push_str(&format!(",rpm_{}", r.name));
        }
        head.push_str(
            ",amplitude_um,joint_k_secant_Nm_per_rad,joint_stage,exaggeration,crossing\n",
        );
        file.writer()
            .write_all(head.as_bytes())
            .map_err(|e| file.error(e))?;
        Ok(Self { file })
    }

    /// Adds frame number `n` (from 1).
    pub fn row(&mut self, n: u64, f: &FrameFacts) -> Result<(), ReportError> {
        let mut line = format!("{n},{}", f.time_s);
        for r in &f.rotor_rpm {
            line.push_str(&format!(",{r}"));
        }
        let (k, stage) = f.joint.map_or((String::new(), String::new()), |(k, s)| {
            (k.to_string(), s.to_string())
        });
        line.push_str(&format!(
            ",{},{k},{stage},{},{}\n",
            f.amplitude_um,
            f.exaggeration,
            f.crossing.map(|c| c.to_string()).unwrap_or_default()
        ));
        let w = self.file.writer();
        match w.write_all(line.as_bytes()) {
            Ok(()) => Ok(()),
            Err(e) => Err(self.file.error(e)),
        }
    }

    /// Writes the file whole; `stopped` (why the export ended early) becomes its last line.
    pub fn finish(mut self, stopped: Option<&str>) -> Result<(), ReportError> {
        if let Some(why) = stopped {
            let line = format!("# incomplete: {}\n", comment_text(why));
            self.file
                .writer()
                .write_all(line.as_bytes())
                .map_err(|e| self.file.error(e))?;
        }
        self.file.commit(false)
    }
}
