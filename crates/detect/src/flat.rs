//! Values of a plain type (`f16`, `f32`) held either in a vector of their own or as a view
//! into bytes shared with their owner (a mapped file), read in place with no copy.

/// A run of `T`s: its own vector, or a view into shared bytes (little-endian, aligned for
/// `T` and a whole number of values long, checked when the view is made). Equal when the
/// values are.
#[derive(Clone)]
pub struct Flat<T>(Repr<T>);

#[derive(Clone)]
enum Repr<T> {
    Owned(Vec<T>),
    Shared(bytes::Bytes),
}

impl<T: bytemuck::Pod> Flat<T> {
    /// A view into `bytes` where this machine reads `T`s as a little-endian file stores
    /// them and `bytes` is aligned for `T` and a whole number of them long; else `None`.
    pub fn view(bytes: bytes::Bytes) -> Option<Flat<T>> {
        (cfg!(target_endian = "little") && bytemuck::try_cast_slice::<u8, T>(&bytes).is_ok()).then_some(Flat(Repr::Shared(bytes)))
    }

    /// The values.
    pub fn as_slice(&self) -> &[T] {
        match &self.0 {
            Repr::Owned(v) => v,
            // Its alignment and length were checked when it was made.
            Repr::Shared(b) => bytemuck::cast_slice(b),
        }
    }

    /// Whether these are a view into shared bytes rather than a copy.
    pub fn is_shared(&self) -> bool {
        matches!(self.0, Repr::Shared(_))
    }
}

impl<T> From<Vec<T>> for Flat<T> {
    fn from(v: Vec<T>) -> Flat<T> {
        Flat(Repr::Owned(v))
    }
}

impl<T: bytemuck::Pod + PartialEq> PartialEq for Flat<T> {
    fn eq(&self, other: &Flat<T>) -> bool {
        self.as_slice() == other.as_slice()
    }
}

impl<T: bytemuck::Pod + std::fmt::Debug> std::fmt::Debug for Flat<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = self.as_slice();
        write!(f, "Flat({} values{}", v.len(), if self.is_shared() { ", shared" } else { "" })?;
        match v {
            [] => write!(f, ")"),
            [a, ..] => write!(f, ", first {a:?})"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Flat;

    #[test]
    fn views_only_what_is_aligned_and_whole() {
        let values: Vec<f32> = vec![1.5, -2.0, 3.25];
        let mut raw = vec![0u8; 4];
        raw.extend(values.iter().flat_map(|v| v.to_le_bytes()));
        let bytes = bytes::Bytes::from(raw);
        // The vector's buffer is at least 4-aligned; one byte in is not.
        let aligned = Flat::<f32>::view(bytes.slice(4..)).unwrap();
        assert!(aligned.is_shared());
        assert_eq!(aligned.as_slice(), &values[..]);
        assert_eq!(aligned, Flat::from(values.clone()));
        assert!(Flat::<f32>::view(bytes.slice(1..13)).is_none());
        assert!(Flat::<f32>::view(bytes.slice(4..15)).is_none());
    }
}
