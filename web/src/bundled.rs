//! The content the playground opens on, chosen at build time by `build.rs`: per system
//! (Hopper, Walker2d, HalfCheetah) the D4RL-like test file's episodes of at least 100 rows,
//! the set `rlsysid eval` reports on (`data/models/<env>-mixed-test-min100-episodes.safetensors`;
//! else the few of `<env>-mixed-test-episodes.safetensors`), each episode's behaviour level
//! ([`episode_level`]), and the models of that system that
//! are in `data/models/`: the `rollout` model, the ensemble (drawn with its band) and the
//! paper's SAC, where each exists. A system without its episodes file is left out; the
//! default one (Hopper) falls back to the test fixtures (one untrained model, two short
//! episodes) when its episodes or rollout model are missing.
//!
//! Where the bytes are: natively in the binary (`include_bytes!`: the native window and
//! the tests open a system at once, wherever they run from); in the browser not in the
//! module but fetched per system when it is opened, from `assets/<file>` beside the page
//! (`scripts/build-web.sh` copies the files there), so the first screen downloads
//! Hopper's files only and the module stays small ([`BundledFile::bytes`] is None there).

/// One bundled file.
#[derive(Clone, Copy, Debug)]
pub struct BundledFile {
    /// What the playground calls it ("rollout", "ensemble", "SAC", "episodes", "model").
    pub label: &'static str,
    /// The file's name.
    pub file: &'static str,
    /// True for the trained content of `data/models/`, false for a test fixture.
    pub real: bool,
    /// Its size in bytes (about what a fetch of it downloads, uncompressed: the page's
    /// packed copy, [`unpack`], is the same size but for the summary it leaves out).
    pub size: u64,
    /// Its bytes, natively; None in the browser, which fetches [`url`](Self::url).
    pub bytes: Option<&'static [u8]>,
}

impl BundledFile {
    /// Where the page finds its packed copy, relative to the page:
    /// `assets/<file>`[`PACKED_SUFFIX`] ([`unpack`] gives back a safetensors file).
    pub fn url(&self) -> String {
        format!("assets/{}{PACKED_SUFFIX}", self.file)
    }
}

/// The suffix of the page's packed copies of the bundled files (`scripts/web-assets.sh`
/// writes them, `build.rs` names them in the preload list).
pub const PACKED_SUFFIX: &str = ".planes";

/// A safetensors file from the page's packed copy of it: the same 8-byte header length and
/// JSON header, then the data section stored as four byte planes (every word's first byte,
/// then every second byte, …; a tail of fewer than 4 bytes as it is), and in an episodes
/// file each tensor (time × variables) column by column, every value as the wrapping
/// difference of its bits (u32) from the row before's, which gzip compresses 8-14 %
/// smaller than the float32 data itself, as the server sends it.
/// `scripts/web-assets.sh` packs; it also leaves out a model's (or an ensemble member's)
/// free-form `training` summary (the core's loader takes its absence as null) and ships
/// its log σ heads as zeros: the playground reads neither (its rollouts are deterministic,
/// tanh of the μ head). Lossless for everything the page reads: those tensors' bytes come
/// back bit for bit.
pub fn unpack(packed: &[u8]) -> Result<Vec<u8>, String> {
    let data = data_start(packed)?;
    let (head, planes) = packed.split_at(data);
    let words = planes.len() / 4;
    let mut out = Vec::with_capacity(packed.len());
    out.extend_from_slice(head);
    out.resize(data + 4 * words, 0);
    for k in 0..4 {
        for (w, &b) in planes[k * words..(k + 1) * words].iter().enumerate() {
            out[data + 4 * w + k] = b;
        }
    }
    out.extend_from_slice(&planes[4 * words..]);
    // an episodes file's tensors: back from columns of bit differences to rows of values
    for (start, end, rows, cols) in episode_matrices(&out[8..data])? {
        let d: Vec<u32> = out[data + start..data + end]
            .chunks_exact(4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        let x = &mut out[data + start..data + end];
        for c in 0..cols {
            let mut acc = 0u32;
            for r in 0..rows {
                acc = acc.wrapping_add(d[c * rows + r]);
                x[4 * (r * cols + c)..4 * (r * cols + c + 1)].copy_from_slice(&acc.to_le_bytes());
            }
        }
    }
    Ok(out)
}

/// The packing [`unpack`] undoes (the byte planes and an episodes file's columns of bit
/// differences, the header as it is): what `scripts/web-assets.sh` does, for the tests.
pub fn pack(file: &[u8]) -> Result<Vec<u8>, String> {
    let data = data_start(file)?;
    let mut bytes = file[data..].to_vec();
    for (start, end, rows, cols) in episode_matrices(&file[8..data])? {
        let x: Vec<u32> = file[data + start..data + end]
            .chunks_exact(4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        for c in 0..cols {
            for r in 0..rows {
                let before = if r == 0 { 0 } else { x[(r - 1) * cols + c] };
                let i = start + 4 * (c * rows + r);
                bytes[i..i + 4].copy_from_slice(&x[r * cols + c].wrapping_sub(before).to_le_bytes());
            }
        }
    }
    let words = bytes.len() / 4;
    let mut out = Vec::with_capacity(file.len());
    out.extend_from_slice(&file[..data]);
    for k in 0..4 {
        out.extend((0..words).map(|w| bytes[4 * w + k]));
    }
    out.extend_from_slice(&bytes[4 * words..]);
    Ok(out)
}

/// (start, end, rows, columns) in the data section of each 2-D float32 tensor of an
/// episodes file (the core's `kind: "episodes"`), from its JSON header; none for any
/// other file.
fn episode_matrices(header: &[u8]) -> Result<Vec<(usize, usize, usize, usize)>, String> {
    let h: serde_json::Value = serde_json::from_slice(header).map_err(|e| format!("its header is not JSON: {e}"))?;
    let kind = h
        .pointer("/__metadata__/rlsysid")
        .and_then(|m| m.as_str())
        .and_then(|m| serde_json::from_str::<serde_json::Value>(m).ok())
        .and_then(|m| m.get("kind").and_then(|k| k.as_str()).map(str::to_string));
    if kind.as_deref() != Some("episodes") {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    for (name, t) in h.as_object().into_iter().flatten() {
        let (Some(dtype), Some(shape), Some(offsets)) = (
            t.get("dtype").and_then(|d| d.as_str()),
            t.get("shape").and_then(|s| s.as_array()),
            t.get("data_offsets").and_then(|o| o.as_array()),
        ) else {
            continue;
        };
        let dims: Vec<usize> = shape.iter().filter_map(|v| v.as_u64()).map(|v| v as usize).collect();
        let offs: Vec<usize> = offsets.iter().filter_map(|v| v.as_u64()).map(|v| v as usize).collect();
        if name == "__metadata__" || dtype != "F32" || dims.len() != 2 || offs.len() != 2 {
            continue;
        }
        if offs[1] < offs[0] || offs[1] - offs[0] != 4 * dims[0] * dims[1] {
            return Err(format!("tensor {name}: its offsets do not fit its shape"));
        }
        out.push((offs[0], offs[1], dims[0], dims[1]));
    }
    Ok(out)
}

/// Where a safetensors file's data section starts (after the header's length and text).
fn data_start(file: &[u8]) -> Result<usize, String> {
    let len: [u8; 8] = file
        .get(..8)
        .and_then(|b| b.try_into().ok())
        .ok_or("shorter than a safetensors header")?;
    usize::try_from(u64::from_le_bytes(len))
        .ok()
        .and_then(|n| n.checked_add(8))
        .filter(|&end| end <= file.len())
        .ok_or_else(|| "its header is longer than the file".to_string())
}

/// The two downloads of a system in the browser: what the forecasts need when the system
/// is opened, and what the simulator view needs when it is first shown (so the first
/// screen downloads no policy).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// The episodes and the models.
    Forecasts,
    /// The policies and their real runs.
    Simulator,
}

/// Which policy drives a model in the simulator view.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum PolicyLevel {
    /// The data's behaviour policies (SB3, `data/policies/<env>-<level>.safetensors`).
    Random,
    #[default]
    Medium,
    Expert,
    /// A policy trained offline inside the learned models (`<env>-offline.safetensors`),
    /// where one exists; its real run is the real runs file's episode 3 where the file
    /// has one.
    Offline,
}

impl PolicyLevel {
    /// Its name, as in the file names ("random", "medium", "expert", "offline").
    pub fn name(self) -> &'static str {
        match self {
            PolicyLevel::Random => "random",
            PolicyLevel::Medium => "medium",
            PolicyLevel::Expert => "expert",
            PolicyLevel::Offline => "offline",
        }
    }

    /// Its episode in the real runs file (0 random, 1 medium, 2 expert, 3 the offline
    /// policy, as `lab/offline/hacker_gap.py --record` writes them; a file recorded before
    /// the offline policy existed has no episode 3, and the simulator then shows the
    /// model's episode alone).
    pub fn real_run(self) -> usize {
        match self {
            PolicyLevel::Random => 0,
            PolicyLevel::Medium => 1,
            PolicyLevel::Expert => 2,
            PolicyLevel::Offline => 3,
        }
    }
}

/// One system's bundled episodes and models.
#[derive(Clone, Copy, Debug)]
pub struct BundledSystem {
    /// "Hopper", "Walker2d" or "HalfCheetah".
    pub name: &'static str,
    pub episodes: BundledFile,
    /// Its models, the `rollout` model first.
    pub models: &'static [BundledFile],
    /// The policies the simulator view drives the models with (the data's behaviour
    /// policies, and an offline-trained one where it exists), in [`PolicyLevel`]'s order.
    pub policies: &'static [(PolicyLevel, BundledFile)],
    /// The behaviour policies' real MuJoCo runs from one start (episode 0 random, 1 medium,
    /// 2 expert), which the simulator starts from and compares with.
    pub real_runs: Option<BundledFile>,
    /// What this system has no bundled file for (e.g. HalfCheetah's SAC), for the user to
    /// read; or, for the fixtures' fallback, why they are shown.
    pub missing: &'static [&'static str],
}

impl BundledSystem {
    /// The files of `part`: the forecasts' the episodes first, then the models in the order
    /// loaded; the simulator's the policies, then the real runs.
    pub fn files(&self, part: Part) -> Box<dyn Iterator<Item = &BundledFile> + '_> {
        match part {
            Part::Forecasts => Box::new(std::iter::once(&self.episodes).chain(self.models)),
            Part::Simulator => Box::new(self.policies.iter().map(|(_, f)| f).chain(&self.real_runs)),
        }
    }

    /// Every file of both parts.
    pub fn all_files(&self) -> impl Iterator<Item = &BundledFile> + '_ {
        self.files(Part::Forecasts).chain(self.files(Part::Simulator))
    }

    /// What downloading `part` takes in the browser (bytes, uncompressed).
    pub fn size(&self, part: Part) -> u64 {
        self.files(part).map(|f| f.size).sum()
    }
}

/// A bundled file's bytes in the binary, natively.
#[cfg(not(target_arch = "wasm32"))]
macro_rules! bundled_bytes {
    ($path:literal) => {
        Some(include_bytes!($path))
    };
}

/// In the browser the bytes are fetched (`assets/<file>`), not carried in the module.
#[cfg(target_arch = "wasm32")]
macro_rules! bundled_bytes {
    ($path:literal) => {
        None
    };
}

include!(concat!(env!("OUT_DIR"), "/bundled.rs"));

/// The system the playground opens on (Hopper, or its fixture stand-in).
pub fn default_system() -> &'static BundledSystem {
    &SYSTEMS[0]
}

/// The bundled system called `name`.
pub fn system(name: &str) -> Option<&'static BundledSystem> {
    SYSTEMS.iter().find(|s| s.name == name)
}

/// The behaviour level of an episode of a D4RL-like test file, as the data file records it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeLevel {
    /// "random", "medium", "expert" or "medium-replay".
    pub level: &'static str,
    /// The episode's length in the data file (rows).
    pub len: usize,
    /// Its return as recorded.
    pub recorded_return: f64,
}

/// The levels, lengths and returns of every episode of the three D4RL-like test files
/// (`data/<env>-mixed-test-v2.hdf5`), in file order, read from the files'
/// `metadata/episode_policies` by `lab/datagen/episode_levels.py` (the episode files
/// `rlsysid export` writes keep each episode's index in its name, `<file>#<index>`, but
/// not its level).
const EPISODE_LEVELS: &str = include_str!("episode_levels.json");

#[derive(serde::Deserialize)]
struct LevelFile {
    level: Vec<String>,
    length: Vec<usize>,
    #[serde(rename = "return")]
    returns: Vec<f64>,
}

#[derive(serde::Deserialize)]
struct LevelTable {
    files: std::collections::BTreeMap<String, LevelFile>,
}

fn level_table() -> &'static LevelTable {
    static TABLE: std::sync::OnceLock<LevelTable> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| serde_json::from_str(EPISODE_LEVELS).expect("web/src/episode_levels.json parses"))
}

/// The level of the episode called `name` (`<file>#<index>`, as `rlsysid export` names
/// them) with `len` rows: None for an episode of another file, or whose length is not the
/// recorded one (then it is not that episode).
pub fn episode_level(name: &str, len: usize) -> Option<EpisodeLevel> {
    let (file, index) = name.rsplit_once('#')?;
    let index: usize = index.parse().ok()?;
    let f = level_table().files.get(file)?;
    let level = f.level.get(index)?;
    (f.length.get(index) == Some(&len)).then(|| EpisodeLevel {
        level: level.as_str(),
        len,
        recorded_return: f.returns.get(index).copied().unwrap_or(f64::NAN),
    })
}
