//! A shard's progress: runs done, failed and the time left.

/// How a shard shows its progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProgressMode {
    /// A bar with runs done, failed and the ETA (on a terminal).
    Bar,
    /// A plain line every few seconds and at the end (in a log).
    Lines,
    /// Nothing.
    Quiet,
}

/// The progress of one shard.
pub struct Progress {
    mode: ProgressMode,
    bar: Option<indicatif::ProgressBar>,
    total: usize,
    done: usize,
    failed: usize,
    started: std::time::Instant,
    last_line: std::time::Instant,
    to_run: usize,
    ran: usize,
}

impl Progress {
    const LINE_EVERY_S: f64 = 5.0;

    /// `total` runs, of which `done` (`failed` of them not ok) are on disk
    /// already and `to_run` are left.
    pub fn new(
        mode: ProgressMode,
        total: usize,
        done: usize,
        failed: usize,
        to_run: usize,
    ) -> Self {
        let bar = (mode == ProgressMode::Bar).then(|| {
            let b = indicatif::ProgressBar::new(total as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} runs, {msg}, eta {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b.set_position(done as u64);
            b.set_message(format!("{failed} failed"));
            b
        });
        let now = std::time::Instant::now();
        Self {
            mode,
            bar,
            total,
            done,
            failed,
            started: now,
            last_line: now,
            to_run,
            ran: 0,
        }
    }

    /// One more run on disk.
    pub fn finished(&mut self, failed: bool) {
        self.done += 1;
        self.ran += 1;
        self.failed += failed as usize;
        if let Some(b) = &self.bar {
            b.set_position(self.done as u64);
            b.set_message(format!("{} failed", self.failed));
        } else if self.mode == ProgressMode::Lines
            && self.last_line.elapsed().as_secs_f64() >= Self::LINE_EVERY_S
        {
            self.last_line = std::time::Instant::now();
            eprintln!("{}", self.line());
        }
    }

    fn line(&self) -> String {
        let elapsed = self.started.elapsed().as_secs_f64();
        let left = self.to_run.saturating_sub(self.ran);
        let eta = if self.ran > 0 {
            format!("{:.0} s", elapsed / self.ran as f64 * left as f64)
        } else {
            "-".into()
        };
        format!(
            "sweep: {}/{} runs done, {} failed, eta {eta}",
            self.done, self.total, self.failed
        )
    }

    /// Clears the bar, or prints the last line.
    pub fn finish(&self) {
        match &self.bar {
            Some(b) => b.finish_and_clear(),
            None if self.mode == ProgressMode::Lines && self.ran > 0 => {
                eprintln!("{}", self.line())
            }
            None => {}
        }
    }
}
