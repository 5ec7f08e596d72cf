//! Little-endian, packed binary fields: the building blocks of navdata and PaVE.
//!
//! The firmware's structs are `#pragma pack(1)` C structs, so every field sits right
//! after the previous one. [`Wire`] describes one field type; structs built from
//! them (see `navdata::options`) get their size and codec by summing their fields.

/// The input ended before a field was complete.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Short;

/// A cursor over borrowed bytes that never panics: every read is bounds-checked.
#[derive(Debug, Clone)]
pub struct Reader<'a> {
    buf: &'a [u8],
}

impl<'a> Reader<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Self { buf }
    }

    /// Bytes not yet read.
    pub fn rest(&self) -> &'a [u8] {
        self.buf
    }

    /// The next `n` bytes, as a slice.
    pub fn take(&mut self, n: usize) -> Result<&'a [u8], Short> {
        let (head, tail) = self.buf.split_at_checked(n).ok_or(Short)?;
        self.buf = tail;
        Ok(head)
    }

    pub fn array<const N: usize>(&mut self) -> Result<[u8; N], Short> {
        let (head, tail) = self.buf.split_first_chunk::<N>().ok_or(Short)?;
        self.buf = tail;
        Ok(*head)
    }

    pub fn u16(&mut self) -> Result<u16, Short> {
        self.array().map(u16::from_le_bytes)
    }

    pub fn u32(&mut self) -> Result<u32, Short> {
        self.array().map(u32::from_le_bytes)
    }
}

/// A fixed-size little-endian field type.
pub trait Wire: Sized {
    /// Encoded size in bytes.
    const SIZE: usize;
    fn read(r: &mut Reader<'_>) -> Result<Self, Short>;
    fn write(&self, out: &mut Vec<u8>);
}

macro_rules! wire_number {
    ($($t:ty),*) => {$(
        impl Wire for $t {
            const SIZE: usize = std::mem::size_of::<$t>();
            fn read(r: &mut Reader<'_>) -> Result<Self, Short> {
                r.array().map(<$t>::from_le_bytes)
            }
            fn write(&self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    )*};
}

wire_number!(u8, i8, u16, i16, u32, i32, u64, f32, f64);

impl<T: Wire + Copy + Default, const N: usize> Wire for [T; N] {
    const SIZE: usize = T::SIZE * N;
    fn read(r: &mut Reader<'_>) -> Result<Self, Short> {
        let mut items = [T::default(); N];
        for item in &mut items {
            *item = T::read(r)?;
        }
        Ok(items)
    }
    fn write(&self, out: &mut Vec<u8>) {
        for item in self {
            item.write(out);
        }
    }
}

/// Defines a packed wire struct: the fields in their on-wire order, each a [`Wire`] type.
/// Generates the struct (with serde and `Default`) and its [`Wire`] impl.
macro_rules! wire_struct {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( $(#[$fmeta:meta])* pub $field:ident : $ty:ty ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
        pub struct $name {
            $( $(#[$fmeta])* pub $field: $ty ),*
        }

        impl $crate::proto::wire::Wire for $name {
            const SIZE: usize = 0 $( + <$ty as $crate::proto::wire::Wire>::SIZE )*;
            fn read(
                r: &mut $crate::proto::wire::Reader<'_>,
            ) -> Result<Self, $crate::proto::wire::Short> {
                // Take the whole struct at once: the field reads below then work on a
                // slice of known length, so the optimiser drops their bounds checks.
                let whole = r.take(<Self as $crate::proto::wire::Wire>::SIZE)?;
                let mut fields = $crate::proto::wire::Reader::new(whole);
                Ok(Self { $( $field: <$ty as $crate::proto::wire::Wire>::read(&mut fields)? ),* })
            }
            fn write(&self, out: &mut Vec<u8>) {
                $( $crate::proto::wire::Wire::write(&self.$field, out); )*
            }
        }
    };
}
pub(crate) use wire_struct;

#[cfg(test)]
mod tests {
    use super::*;

    wire_struct! {
        /// A test struct mixing widths, to check packing.
        pub struct Mixed {
            pub a: u8,
            pub b: u32,
            pub c: [i16; 2],
            pub d: f64,
        }
    }

    #[test]
    fn packed_size_is_the_sum_of_fields() {
        assert_eq!(Mixed::SIZE, 1 + 4 + 4 + 8);
    }

    #[test]
    fn struct_round_trips_little_endian() {
        let m = Mixed {
            a: 7,
            b: 0x0102_0304,
            c: [-2, 300],
            d: 1.5,
        };
        let mut out = Vec::new();
        m.write(&mut out);
        assert_eq!(&out[..5], &[7, 4, 3, 2, 1]);
        assert_eq!(Mixed::read(&mut Reader::new(&out)), Ok(m));
    }

    #[test]
    fn short_input_is_an_error_not_a_panic() {
        let bytes = [1u8, 2, 3];
        assert_eq!(Mixed::read(&mut Reader::new(&bytes)), Err(Short));
        assert_eq!(<[u32; 2]>::read(&mut Reader::new(&bytes)), Err(Short));
        assert_eq!(Reader::new(&bytes).u32(), Err(Short));
    }
}
