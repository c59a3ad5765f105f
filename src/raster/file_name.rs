//! Ids from files as file names. A scenario id is whatever the file says (`../x`, `/abs`, a
//! megabyte of text), so it is encoded, never joined as a path.
//!
//! ASCII letters, digits, `-` and `_` stay as they are (real WOMD ids are hex, so they read as
//! themselves); every other byte becomes `%XX`. The encoding is one-to-one, so two different
//! ids never share a name, and it never yields `/`, `.` or an empty name. Ids longer than
//! [`MAX_ENCODED_BYTES`] once encoded are cut there and tagged `~` plus a 64-bit hash of the
//! whole id (`~` cannot occur in an encoded id, so a cut name never equals an uncut one).

/// Longest encoded id kept whole, well under the usual 255-byte file-name limit with room for
/// `_<track id>.png`.
pub const MAX_ENCODED_BYTES: usize = 160;

/// The id as a file-name stem (see the module documentation); the empty id is `%`.
pub fn file_stem(id: &str) -> String {
    if id.is_empty() {
        return "%".into();
    }
    let mut stem = String::with_capacity(id.len());
    for byte in id.bytes() {
        if byte.is_ascii_alphanumeric() || byte == b'-' || byte == b'_' {
            stem.push(byte as char);
        } else {
            stem.push_str(&format!("%{byte:02X}"));
        }
        if stem.len() > MAX_ENCODED_BYTES {
            break;
        }
    }
    if stem.len() <= MAX_ENCODED_BYTES {
        return stem;
    }
    // Cut before a partial escape, so that the kept part still decodes.
    let mut cut = MAX_ENCODED_BYTES;
    while stem[..cut].ends_with('%') || stem[..cut.saturating_sub(1)].ends_with('%') {
        cut -= 1;
    }
    stem.truncate(cut);
    format!("{stem}~{:016x}", fnv1a(id.as_bytes()))
}

/// FNV-1a, 64 bits: stable across builds and platforms, unlike `std`'s hasher.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |hash, &b| {
        (hash ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn safe_ids_stay_and_others_are_escaped() {
        assert_eq!(file_stem("1a2b3c4d5e6f7a8b"), "1a2b3c4d5e6f7a8b");
        assert_eq!(file_stem("a-b_C"), "a-b_C");
        assert_eq!(file_stem("../x"), "%2E%2E%2Fx");
        assert_eq!(file_stem("/abs"), "%2Fabs");
        assert_eq!(file_stem("a b"), "a%20b");
        assert_eq!(file_stem("é"), "%C3%A9");
        assert_eq!(file_stem(""), "%");
        assert_eq!(file_stem("\0"), "%00");
    }

    #[test]
    fn ids_that_look_alike_get_different_names() {
        let ids = ["a/b", "a_b", "a%2Fb", "a.b", "a b", "a%b", "%", ""];
        let stems: std::collections::BTreeSet<String> = ids.iter().map(|i| file_stem(i)).collect();
        assert_eq!(stems.len(), ids.len(), "{stems:?}");
    }

    #[test]
    fn long_ids_are_cut_and_tagged_with_a_hash_of_the_whole_id() {
        let long_a = "a".repeat(10_000);
        let long_b = format!("{}b", "a".repeat(9_999));
        let (a, b) = (file_stem(&long_a), file_stem(&long_b));
        assert_ne!(a, b);
        assert!(a.len() <= MAX_ENCODED_BYTES + 17 && a.contains('~'), "{a}");
        // Cut inside escapes: never a dangling `%` or `%X`.
        let dots = file_stem(&".".repeat(1000));
        let kept = dots.split('~').next().unwrap();
        assert_eq!(kept.len() % 3, 0, "{dots}");
        assert_eq!(
            file_stem(&"a".repeat(MAX_ENCODED_BYTES)),
            "a".repeat(MAX_ENCODED_BYTES)
        );
    }
}
