//! Serde forms of the fixed-size types: sensors as 5 numbers, angles as 5 rows of 3,
//! covariances as 5 rows of 5. Lengths are checked with errors that say what was
//! expected, and non-finite numbers are refused on the way in (serde_json itself
//! refuses `1e999`, and never writes NaN as anything but `null`).
use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Refuses a non-finite entry, naming it `item` and numbering it from 1 (sensors from
/// 1 = thumb, joints from 1 = j1), as every error detail of the server does.
fn finite<E: serde::de::Error>(what: &str, item: &str, values: &[f64]) -> Result<(), E> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(E::custom(format!(
            "{what}: {item} {} is not a finite number",
            i + 1
        ))),
        None => Ok(()),
    }
}

fn exact<E: serde::de::Error, T>(what: &str, v: Vec<T>, n: usize) -> Result<Vec<T>, E> {
    if v.len() == n {
        Ok(v)
    } else {
        Err(E::custom(format!(
            "{what}: expected {n} values, got {}",
            v.len()
        )))
    }
}

/// `Sensors` as `[s1, s2, s3, s4, s5]`, thumb first.
pub mod sensors {
    use super::*;
    use crate::estimation::Sensors;

    pub fn serialize<S: Serializer>(v: &Sensors, ser: S) -> Result<S::Ok, S::Error> {
        <[f64; 5]>::from(*v).serialize(ser)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(de: D) -> Result<Sensors, D::Error> {
        let v = exact("sensor vector", Vec::<f64>::deserialize(de)?, 5)?;
        finite("sensor vector", "sensor", &v)?;
        Ok(Sensors::from_column_slice(&v))
    }
}

/// `Vec<Sensors>` as a list of 5-number lists.
pub mod sensors_vec {
    use super::*;
    use crate::estimation::Sensors;

    pub fn serialize<S: Serializer>(v: &[Sensors], ser: S) -> Result<S::Ok, S::Error> {
        let rows: Vec<[f64; 5]> = v.iter().map(|s| <[f64; 5]>::from(*s)).collect();
        rows.serialize(ser)
    }

    /// One frame of the list. Anything but a list is refused in words that show the
    /// usual mistake, a single frame sent bare (`[s1, ...]` for `[[s1, ...]]`).
    struct Row(Vec<f64>);

    impl<'de> Deserialize<'de> for Row {
        fn deserialize<D: Deserializer<'de>>(de: D) -> Result<Row, D::Error> {
            struct Frame;
            impl<'de> serde::de::Visitor<'de> for Frame {
                type Value = Vec<f64>;

                fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                    f.write_str(
                        "a frame, a list of 5 numbers: `fist` and `frames` are lists of \
                         frames, so a single frame is written [[s1, s2, s3, s4, s5]]",
                    )
                }

                fn visit_seq<A: serde::de::SeqAccess<'de>>(
                    self,
                    mut seq: A,
                ) -> Result<Vec<f64>, A::Error> {
                    let mut v = Vec::new();
                    while let Some(x) = seq.next_element()? {
                        v.push(x);
                    }
                    Ok(v)
                }
            }
            de.deserialize_seq(Frame).map(Row)
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(de: D) -> Result<Vec<Sensors>, D::Error> {
        let rows = Vec::<Row>::deserialize(de)?;
        rows.into_iter()
            .enumerate()
            .map(|(i, Row(r))| {
                let what = format!("sensor vector {i}");
                let r = exact(&what, r, 5)?;
                finite(&what, "sensor", &r)?;
                Ok(Sensors::from_column_slice(&r))
            })
            .collect()
    }
}

/// `JointAngles` as 5 rows (thumb first) of `[j1, j2, j3]`.
pub mod angles {
    use super::*;
    use crate::estimation::JointAngles;

    pub fn to_rows(a: &JointAngles) -> [[f64; 3]; 5] {
        std::array::from_fn(|i| std::array::from_fn(|j| a[(i, j)]))
    }

    pub fn serialize<S: Serializer>(v: &JointAngles, ser: S) -> Result<S::Ok, S::Error> {
        to_rows(v).serialize(ser)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(de: D) -> Result<JointAngles, D::Error> {
        let rows = exact("joint angles", Vec::<Vec<f64>>::deserialize(de)?, 5)?;
        let mut out = JointAngles::zeros();
        for (i, r) in rows.into_iter().enumerate() {
            let what = format!("joint angles of finger {}", i + 1);
            let r = exact(&what, r, 3)?;
            finite(&what, "joint", &r)?;
            for (j, v) in r.into_iter().enumerate() {
                out[(i, j)] = v;
            }
        }
        Ok(out)
    }
}

/// `Covariance` as 5 rows of 5.
pub mod covariance {
    use super::*;
    use crate::estimation::Covariance;

    pub fn serialize<S: Serializer>(v: &Covariance, ser: S) -> Result<S::Ok, S::Error> {
        let rows: [[f64; 5]; 5] = std::array::from_fn(|i| std::array::from_fn(|j| v[(i, j)]));
        rows.serialize(ser)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(de: D) -> Result<Covariance, D::Error> {
        let rows = exact("covariance", Vec::<Vec<f64>>::deserialize(de)?, 5)?;
        let mut out = Covariance::zeros();
        for (i, r) in rows.into_iter().enumerate() {
            let what = format!("covariance row {}", i + 1);
            let r = exact(&what, r, 5)?;
            finite(&what, "column", &r)?;
            for (j, v) in r.into_iter().enumerate() {
                out[(i, j)] = v;
            }
        }
        if (0..5).any(|i| {
            (0..i).any(|j| (out[(i, j)] - out[(j, i)]).abs() > 1e-9 * (1.0 + out[(i, j)].abs()))
        }) {
            return Err(D::Error::custom("covariance: matrix is not symmetric"));
        }
        Ok(out)
    }
}
