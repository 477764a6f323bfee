//! Exact serde readers shared by the scenario file and the world's settings: fixed-size
//! arrays of numbers that must have exactly `N` elements (serde's own array visitor
//! ignores extra elements) and lists of `[a, b]` pairs, with errors that name the field.
//!
//! A bottom file: it imports nothing of the crate.

use serde::de::{self, DeserializeSeed, Deserializer, IgnoredAny, SeqAccess, Visitor};

/// Read a fixed-size array of numbers that must have exactly `N` elements; `field` (e.g.
/// `ndo.gains`) and `what` (e.g. `[l_alpha, l_q, l_delta]`) name it in errors.
pub(crate) fn exact_numbers<'de, D: Deserializer<'de>, const N: usize>(
    d: D,
    field: &str,
    what: &str,
) -> Result<[f64; N], D::Error> {
    d.deserialize_seq(ExactNumbers::<N> { field, what })
}

/// Read a list of `[a, b]` pairs (each exactly two numbers); `field` names the list.
pub(crate) fn number_pairs<'de, D: Deserializer<'de>>(
    d: D,
    field: &str,
    what: &str,
) -> Result<Vec<[f64; 2]>, D::Error> {
    d.deserialize_seq(NumberPairs { field, what })
}

pub(crate) struct ExactNumbers<'a, const N: usize> {
    pub(crate) field: &'a str,
    pub(crate) what: &'a str,
}

impl<'de, const N: usize> Visitor<'de> for ExactNumbers<'_, N> {
    type Value = [f64; N];

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "{}: exactly {N} numbers {}", self.field, self.what)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let mut out = [0.0; N];
        let mut found = 0usize;
        let mut ended = false;
        while found < N && !ended {
            match seq.next_element::<f64>() {
                Ok(Some(v)) => {
                    out[found] = v;
                    found += 1;
                }
                Ok(None) => ended = true,
                Err(e) => return Err(de::Error::custom(format_args!("{}[{found}]: {e}", self.field))),
            }
        }
        // count (and consume) whatever follows, of any type
        while !ended && seq.next_element::<IgnoredAny>()?.is_some() {
            found += 1;
        }
        if found == N {
            Ok(out)
        } else {
            Err(de::Error::custom(format_args!(
                "{}: expected exactly {N} numbers {}, found {found} element{}",
                self.field,
                self.what,
                if found == 1 { "" } else { "s" }
            )))
        }
    }
}

impl<'de, const N: usize> DeserializeSeed<'de> for ExactNumbers<'_, N> {
    type Value = [f64; N];

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_seq(self)
    }
}

pub(crate) struct NumberPairs<'a> {
    pub(crate) field: &'a str,
    pub(crate) what: &'a str,
}

impl<'de> Visitor<'de> for NumberPairs<'_> {
    type Value = Vec<[f64; 2]>;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "{}: a list of {}", self.field, self.what)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let mut out = Vec::new();
        loop {
            let field = format!("{}[{}]", self.field, out.len());
            match seq.next_element_seed(ExactNumbers::<2> { field: &field, what: self.what })? {
                Some(p) => out.push(p),
                None => return Ok(out),
            }
        }
    }
}
