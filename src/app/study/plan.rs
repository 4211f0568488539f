//! Which runs a study makes: run `i`'s point and seed are a pure function
//! of the study file and `i`, so any shard computes any run's parameters
//! on its own.

use super::spec::{Mode, Study};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The runs of a study: `points x seeds`, run `i` being point `i / seeds`
/// with its `i % seeds`-th seed.
#[derive(Debug, Clone)]
pub struct Plan {
    mode: Mode,
    sample_seed: u64,
    /// Grid values per axis.
    grids: Vec<Vec<toml::Value>>,
    /// Latin hypercube: per axis, the stratum of each point.
    strata: Vec<Vec<usize>>,
    points: usize,
    seeds: usize,
    seed_start: u64,
}

/// One run's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct RunParams {
    /// Run index in the study.
    pub run: usize,
    /// Point index.
    pub point: usize,
    /// `sim.seed`.
    pub seed: u64,
    /// One value per axis.
    pub values: Vec<toml::Value>,
}

impl Plan {
    /// The plan of `study`, whose base scene has `sim.seed = scene_seed`.
    pub fn new(study: &Study, scene_seed: u64) -> Self {
        let points = study.point_count();
        let strata = if study.mode == Mode::Lhs {
            (0..study.axes.len())
                .map(|k| {
                    let mut perm: Vec<usize> = (0..points).collect();
                    let seed = crate::seed::study_draw(study.sample_seed, k as u64 + 1, u64::MAX);
                    perm.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
                    perm
                })
                .collect()
        } else {
            Vec::new()
        };
        Self {
            mode: study.mode,
            sample_seed: study.sample_seed,
            grids: study.axes.iter().map(|a| a.grid()).collect(),
            strata,
            points,
            seeds: study.seeds,
            seed_start: study.seed_start.unwrap_or(scene_seed),
        }
    }

    /// Runs in the study.
    pub fn runs(&self) -> usize {
        self.points * self.seeds
    }

    /// Points in the study.
    pub fn points(&self) -> usize {
        self.points
    }

    /// The parameters of run `run` of `study`.
    pub fn run(&self, study: &Study, run: usize) -> RunParams {
        let point = run / self.seeds;
        RunParams {
            run,
            point,
            seed: self.seed_start.wrapping_add((run % self.seeds) as u64),
            values: self.point(study, point),
        }
    }

    /// The first run of each point.
    pub fn first_runs(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.points).map(|p| p * self.seeds)
    }

    /// The axis values of point `p`.
    pub fn point(&self, study: &Study, p: usize) -> Vec<toml::Value> {
        match self.mode {
            Mode::Grid => {
                // Mixed radix, the last axis fastest.
                let mut rest = p;
                let mut out = vec![toml::Value::Boolean(false); self.grids.len()];
                for (k, g) in self.grids.iter().enumerate().rev() {
                    out[k] = g[rest % g.len()].clone();
                    rest /= g.len();
                }
                out
            }
            Mode::Random => {
                let mut rng = ChaCha8Rng::seed_from_u64(crate::seed::study_draw(
                    self.sample_seed,
                    0,
                    p as u64,
                ));
                study
                    .axes
                    .iter()
                    .map(|a| a.at(rng.random::<f64>()))
                    .collect()
            }
            Mode::Lhs => {
                let mut rng = ChaCha8Rng::seed_from_u64(crate::seed::study_draw(
                    self.sample_seed,
                    0,
                    p as u64,
                ));
                let n = self.points as f64;
                study
                    .axes
                    .iter()
                    .zip(&self.strata)
                    .map(|(a, s)| a.at((s[p] as f64 + rng.random::<f64>()) / n))
                    .collect()
            }
        }
    }

    /// The `--set` overrides of a run: the study's `set`, then every axis
    /// key at its value, then `sim.seed`.
    pub fn overrides(&self, study: &Study, params: &RunParams) -> Vec<String> {
        let mut out = study.set.clone();
        for (axis, v) in study.axes.iter().zip(&params.values) {
            for k in &axis.keys {
                out.push(format!("{k}={v}"));
            }
        }
        out.push(format!("sim.seed={}", params.seed));
        out
    }
}

/// A slice of a study's runs: run `i` belongs to shard `i % count`
/// (interleaved, so neighbouring points, which cost alike, spread over
/// the shards).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, from 0.
    pub index: usize,
    /// Shards in all.
    pub count: usize,
}

impl Shard {
    /// The whole study.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Whether run `run` is this shard's.
    pub fn owns(&self, run: usize) -> bool {
        run % self.count == self.index
    }

    /// The folder name of the shard's part: `shard=0003-of-0008`.
    pub fn folder(&self) -> String {
        format!("shard={:04}-of-{:04}", self.index, self.count)
    }
}

/// A batch engine's array task, as its environment gives it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ArrayTask {
    /// The shard it runs.
    pub shard: Shard,
    /// The engine's name ("Slurm", "Kubernetes"...).
    pub engine: &'static str,
    /// A Slurm array's first task id and step.
    pub slurm_array: Option<(usize, usize)>,
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// Parses `I/N` (I from 0).
    pub fn parse(s: &str) -> Result<Self, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("--shard '{s}' is not I/N (for example 0/8) or auto"))?;
        let parse = |x: &str, what: &str| {
            x.trim()
                .parse::<usize>()
                .map_err(|_| format!("--shard '{s}': {what} '{x}' is not a whole number"))
        };
        Self::checked(parse(i, "I")?, parse(n, "N")?).map_err(|m| format!("--shard '{s}': {m}"))
    }

    fn checked(index: usize, count: usize) -> Result<Self, String> {
        if count == 0 {
            return Err("the shard count must be >= 1".into());
        }
        if count > super::spec::MAX_RUNS {
            return Err(format!(
                "{count} shards is more than a study's most runs ({}); use fewer",
                super::spec::MAX_RUNS
            ));
        }
        if index >= count {
            return Err(format!(
                "shard index {index} is not below the count {count} (indices count from 0)"
            ));
        }
        Ok(Self { index, count })
    }

    /// The shard a batch engine's array task is, from its environment
    /// (`var` reads a variable), and the engine's name. Slurm job arrays,
    /// Kubernetes Indexed Jobs (the count from `count` or
    /// `COTELEOP_SHARD_COUNT`), AWS Batch and Google Batch array jobs.
    pub fn from_env(
        var: impl Fn(&str) -> Option<String>,
        count: Option<usize>,
    ) -> Result<(Self, &'static str), String> {
        Self::from_env_in(var, count, None).map(|t| (t.shard, t.engine))
    }

    /// [`Self::from_env`] for a study folder that may exist already: its
    /// sharding decides the count, and a Slurm task's shard is its id
    /// against the array that made the folder, so that a task resubmitted
    /// alone (`--array=3,5`) runs the shard it ran the first time. Also the
    /// Slurm array's first id and step, for a new folder's record.
    pub fn from_env_in(
        var: impl Fn(&str) -> Option<String>,
        count: Option<usize>,
        existing: Option<super::manifest::Sharding>,
    ) -> Result<ArrayTask, String> {
        let num = |name: &str| -> Result<Option<usize>, String> {
            match var(name) {
                None => Ok(None),
                Some(v) => v
                    .trim()
                    .parse::<usize>()
                    .map(Some)
                    .map_err(|_| format!("--shard auto: {name}='{v}' is not a whole number")),
            }
        };
        let need = |name: &str, engine: &str| -> Result<usize, String> {
            num(name)?.ok_or_else(|| {
                format!("--shard auto: {engine} sets an index but {name} is not set")
            })
        };
        let shard = |index: usize, count: usize, engine: &'static str, vars: &str| {
            Self::checked(index, count)
                .map(|shard| ArrayTask {
                    shard,
                    engine,
                    slurm_array: None,
                })
                .map_err(|m| format!("--shard auto: {engine} ({vars}): {m}"))
        };
        let no_count = |engine: &str| -> Result<(), String> {
            match count {
                Some(_) => Err(format!(
                    "--shard auto: --shard-count is for Kubernetes Indexed Jobs; {engine} gives the count itself, leave it out"
                )),
                None => Ok(()),
            }
        };
        if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
            no_count("Slurm")?;
            let env_min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let env_step = num("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
            let env_n = need("SLURM_ARRAY_TASK_COUNT", "Slurm")?;
            // A folder that exists decides: its array (or, for a folder
            // another engine or a hand made, indices from 0) and its count.
            let (min, step, n) = match existing {
                None => (env_min, env_step, env_n),
                Some(e) => {
                    let (min, step) = e.slurm_array.unwrap_or(if env_n == e.count {
                        (env_min, env_step)
                    } else {
                        (0, 1)
                    });
                    (min, step, e.count)
                }
            };
            let offset = id.checked_sub(min).ok_or_else(|| {
                format!("--shard auto: Slurm: SLURM_ARRAY_TASK_ID {id} is below SLURM_ARRAY_TASK_MIN {min}")
            })?;
            if offset % step != 0 {
                return Err(format!(
                    "--shard auto: Slurm: task {id} is not on the array's step {step} from {min}; submit --array=MIN-MAX or MIN-MAX:STEP as given"
                ));
            }
            let index = offset / step;
            return shard(
                index,
                n,
                "Slurm",
                "SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN of SLURM_ARRAY_TASK_COUNT",
            )
            .map(|t| ArrayTask {
                slurm_array: Some((min, step)),
                ..t
            });
        }
        if let Some(index) = num("JOB_COMPLETION_INDEX")? {
            let n = match count {
                Some(n) => n,
                None => num("COTELEOP_SHARD_COUNT")?.ok_or_else(|| {
                    "--shard auto: a Kubernetes Indexed Job (JOB_COMPLETION_INDEX) does not say how many shards there are: pass --shard-count N or set COTELEOP_SHARD_COUNT to the Job's completions".to_string()
                })?,
            };
            return shard(
                index,
                n,
                "Kubernetes",
                "JOB_COMPLETION_INDEX of the shard count",
            );
        }
        if let Some(index) = num("AWS_BATCH_JOB_ARRAY_INDEX")? {
            no_count("AWS Batch")?;
            let n = need("AWS_BATCH_JOB_ARRAY_SIZE", "AWS Batch")?;
            return shard(
                index,
                n,
                "AWS Batch",
                "AWS_BATCH_JOB_ARRAY_INDEX of AWS_BATCH_JOB_ARRAY_SIZE",
            );
        }
        if let Some(index) = num("BATCH_TASK_INDEX")? {
            no_count("Google Batch")?;
            let n = need("BATCH_TASK_COUNT", "Google Batch")?;
            return shard(
                index,
                n,
                "Google Batch",
                "BATCH_TASK_INDEX of BATCH_TASK_COUNT",
            );
        }
        Err("--shard auto: no batch engine's array index in the environment (SLURM_ARRAY_TASK_ID, JOB_COMPLETION_INDEX, AWS_BATCH_JOB_ARRAY_INDEX or BATCH_TASK_INDEX); give --shard I/N".into())
    }
}
