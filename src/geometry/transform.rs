//! Instance placements as an engine holds them: glam's [`Affine3A`] and
//! [`Mat4`], and with the `mint` feature mint's column-major 4x4 and 3x4
//! matrices, which nalgebra, cgmath and glam itself convert to.

use glam::{Affine3A, Mat4};

/// An affine placement of an instance in the world.
pub trait Transform: Copy {
    /// The placement as glam's `Affine3A`.
    fn to_affine(self) -> Affine3A;
}

impl Transform for Affine3A {
    #[inline]
    fn to_affine(self) -> Affine3A {
        self
    }
}

/// The last row of the matrix is not read (it is `(0, 0, 0, 1)` for an
/// affine transform).
impl Transform for Mat4 {
    #[inline]
    fn to_affine(self) -> Affine3A {
        Affine3A::from_mat4(self)
    }
}

/// A 4x4 column-major matrix; the last row is not read.
#[cfg(feature = "mint")]
impl Transform for mint::ColumnMatrix4<f32> {
    #[inline]
    fn to_affine(self) -> Affine3A {
        Affine3A::from_mat4(self.into())
    }
}

/// Three columns of the linear part and the translation.
#[cfg(feature = "mint")]
impl Transform for mint::ColumnMatrix3x4<f32> {
    #[inline]
    fn to_affine(self) -> Affine3A {
        Affine3A::from_cols(self.x.into(), self.y.into(), self.z.into(), self.w.into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn every_form_gives_the_same_placement() {
        let a = Affine3A::from_scale_rotation_translation(
            Vec3::new(2.0, 1.0, 0.5),
            glam::Quat::from_rotation_y(0.3),
            Vec3::new(1.0, -2.0, 3.0),
        );
        assert_eq!(a.to_affine(), a);
        assert_eq!(Mat4::from(a).to_affine(), a);
        #[cfg(feature = "mint")]
        {
            let m: mint::ColumnMatrix4<f32> = Mat4::from(a).into();
            assert_eq!(m.to_affine(), a);
            let c = mint::ColumnMatrix3x4 {
                x: a.matrix3.x_axis.into(),
                y: a.matrix3.y_axis.into(),
                z: a.matrix3.z_axis.into(),
                w: a.translation.into(),
            };
            assert_eq!(c.to_affine(), a);
        }
    }
}
