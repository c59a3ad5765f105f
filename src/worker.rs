//! Worker threads that fail loudly: a panic inside one unit of parallel work becomes an error
//! value the caller can name (stage, file, record), instead of unwinding through rayon into a
//! bare panic or, worse, a silently shorter output.

use std::panic::{AssertUnwindSafe, catch_unwind};

/// Runs `work`, turning a panic into its message. The work's state is not used after a panic
/// (the caller reports the error and stops), so asserting unwind safety is sound.
pub fn catch_panic<T>(work: impl FnOnce() -> T) -> Result<T, String> {
    catch_unwind(AssertUnwindSafe(work)).map_err(|payload| {
        payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "panicked (no message)".into())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panics_become_their_message() {
        assert_eq!(catch_panic(|| 3), Ok(3));
        assert_eq!(catch_panic(|| panic!("boom")), Err::<(), _>("boom".into()));
        let n = 7;
        assert_eq!(
            catch_panic(|| panic!("bad {n}")),
            Err::<(), _>("bad 7".into())
        );
    }
}
