//! How an error is shown as text where it is not returned: its message and its causes', joined
//! with ": " on one line, as `main` prints the errors it gets (anyhow's `{:#}`).

use std::error::Error;

/// `error`'s message, then each cause's.
pub fn chain(error: &dyn Error) -> String {
    let mut line = error.to_string();
    let mut cause = error.source();
    while let Some(e) = cause {
        line.push_str(": ");
        line.push_str(&e.to_string());
        cause = e.source();
    }
    line
}
