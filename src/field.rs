//! The one error type for a value that cannot be used: the dotted scene
//! field it sits at and what to do about it. The plant, the channel, the
//! operator and the controllers all report bad parameters this way; the
//! compile stage prefixes the field with the table it handed over
//! ([`FieldError::within`]) and locates it in the scene file.

/// A scene value that cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct FieldError {
    /// Dotted path, relative to the table the constructor was given
    /// (`stiffness_n_per_m`), or from the scene's root after
    /// [`FieldError::within`] (`sponge.stiffness_n_per_m`).
    pub field: String,
    /// What is wrong and how to fix it.
    pub message: String,
}

impl FieldError {
    /// An error at `field`.
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }

    /// The same error seen from the table holding `prefix`: the field
    /// becomes `prefix.field` (or `prefix` when the field is empty).
    pub fn within(mut self, prefix: &str) -> Self {
        self.field = match (prefix.is_empty(), self.field.is_empty()) {
            (true, _) => self.field,
            (false, true) => prefix.to_string(),
            (false, false) if self.field.starts_with('[') => format!("{prefix}{}", self.field),
            (false, false) => format!("{prefix}.{}", self.field),
        };
        self
    }
}

/// Every field error found so far; a stage that finds one goes on to find
/// the others.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FieldErrors(pub Vec<FieldError>);

/// How far from the world's origin a scene may place anything, m.
pub const MAX_WORLD_M: f64 = 1e4;

impl FieldErrors {
    /// Records an error at `field`.
    pub fn push(&mut self, field: impl Into<String>, message: impl Into<String>) {
        self.0.push(FieldError::new(field, message));
    }

    /// Records `e`.
    pub fn add(&mut self, e: FieldError) {
        self.0.push(e);
    }

    /// The value of `r`, recording its error (prefixed by `prefix`) if it has one.
    pub fn take<T>(&mut self, prefix: &str, r: Result<T, FieldError>) -> Option<T> {
        match r {
            Ok(v) => Some(v),
            Err(e) => {
                self.0.push(e.within(prefix));
                None
            }
        }
    }

    /// Whether every value of `v` is finite, recording the first that is
    /// not as `field[i]`.
    pub fn finite(&mut self, field: &str, v: &[f64]) -> bool {
        match v.iter().position(|x| !x.is_finite()) {
            None => true,
            Some(i) => {
                self.push(
                    format!("{field}[{i}]"),
                    format!("must be a finite number, got {}", v[i]),
                );
                false
            }
        }
    }

    /// Whether `v` is a place in the world: finite, every coordinate
    /// within [`MAX_WORLD_M`] of the origin (a body at 1e308 m hangs the
    /// broad phase), recording the first that is not as `field[i]`.
    pub fn position(&mut self, field: &str, v: &[f64]) -> bool {
        if !self.finite(field, v) {
            return false;
        }
        match v.iter().position(|x| x.abs() > MAX_WORLD_M) {
            None => true,
            Some(i) => {
                self.push(
                    format!("{field}[{i}]"),
                    format!(
                        "{:e} m is beyond {MAX_WORLD_M} m from the origin; the scene's bodies must lie within it",
                        v[i]
                    ),
                );
                false
            }
        }
    }

    /// Whether none was found.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// `Ok(value)` when none was found.
    pub fn into_result<T>(self, value: T) -> Result<T, FieldErrors> {
        if self.0.is_empty() {
            Ok(value)
        } else {
            Err(self)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn within_joins_paths() {
        assert_eq!(FieldError::new("k", "m").within("a.b").field, "a.b.k");
        assert_eq!(FieldError::new("", "m").within("a").field, "a");
        assert_eq!(FieldError::new("[2]", "m").within("q0").field, "q0[2]");
        assert_eq!(FieldError::new("k", "m").within("").field, "k");
    }
}
