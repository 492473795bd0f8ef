//! Element matrices: Timoshenko shaft elements, rigid disks, the bolted joint's linear part and
//! linear bearings.
//!
//! Conventions (Nelson & McVaugh 1976; Friswell et al. 2010, ch. 5; ROSS): every node carries
//! `[x, y, α, β]`, lateral displacements in m and rotations in rad, with α the rotation about x
//! and β about y, right-handed, so that the bending slopes are `dx/dz = +β` and `dy/dz = −α`.
//! Spin is about +z; forward whirl turns from x toward y. The equations of motion read
//! `M q̈ + (C + Ω G) q̇ + K q = F` with `G` skew-symmetric.
//!
//! The 8×8 element matrices are built from 4×4 matrices of the x–z plane (DOF `x, β`), mapped
//! to the y–z plane (DOF `y, α`) by `T = diag(1, −1, 1, −1)`, because `α = −dy/dz`. The
//! gyroscopic matrix is derived from the same rotation interpolation as the rotary inertia
//! (`G = 2ρI ∫ (N_αᵀ N_β − N_βᵀ N_α) dz`), so the two can never disagree in sign.

use nalgebra::{SMatrix, SVector};

/// 8×8 element matrix on `[x1, y1, α1, β1, x2, y2, α2, β2]`.
pub type Mat8 = SMatrix<f64, 8, 8>;
/// 4×4 matrix on one node's `[x, y, α, β]`.
pub type Mat4 = SMatrix<f64, 4, 4>;
/// 4×4 matrix in one bending plane.
type Plane4 = SMatrix<f64, 4, 4>;

/// Local indices of the x–z plane DOF `(x1, β1, x2, β2)` in the 8-DOF element vector.
const XZ: [usize; 4] = [0, 3, 4, 7];
/// Local indices of the y–z plane DOF `(y1, α1, y2, α2)` in the 8-DOF element vector.
const YZ: [usize; 4] = [1, 2, 5, 6];
/// Sign map from the x–z plane to the y–z plane (`α = −dy/dz`).
const T_SIGN: [f64; 4] = [1.0, -1.0, 1.0, -1.0];

/// Material of a shaft element (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Young's modulus E, Pa.
    pub e: f64,
    /// Shear modulus G, Pa.
    pub g: f64,
    /// Density ρ, kg/m³.
    pub rho: f64,
}

impl Material {
    /// Poisson's ratio implied by E and G: `ν = E / (2G) − 1`.
    pub fn poisson(&self) -> f64 {
        self.e / (2.0 * self.g) - 1.0
    }
}

/// Geometry and material of one Timoshenko shaft element.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShaftElement {
    /// Length l, m.
    pub length: f64,
    /// Outer diameter D, m.
    pub outer_diameter: f64,
    /// Inner diameter d, m (0 for a solid shaft).
    pub inner_diameter: f64,
    /// Material.
    pub material: Material,
    /// Include shear deformation (Timoshenko). `false` gives Euler–Bernoulli (φs = 0).
    pub shear: bool,
    /// Include rotary inertia.
    pub rotary_inertia: bool,
    /// A conical element: its outer and inner diameters at the right-hand node, m (the
    /// fields above are then those at the left-hand node); `None` for a cylinder.
    pub taper: Option<Taper>,
}

/// The right-hand diameters of a conical element, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Taper {
    /// Outer diameter at the right-hand node, m.
    pub outer_diameter: f64,
    /// Inner diameter at the right-hand node, m.
    pub inner_diameter: f64,
}

/// Five-point Gauss–Legendre nodes on [0, 1] and weights: exact for polynomials of degree
/// up to 9, which covers every integrand of a conical element (section area quadratic and
/// inertia quartic in z, shape functions cubic).
const GAUSS5: [(f64, f64); 5] = [
    (0.046_910_077_030_668_004, 0.118_463_442_528_094_54),
    (0.230_765_344_947_158_45, 0.239_314_335_249_683_23),
    (0.5, 0.284_444_444_444_444_45),
    (0.769_234_655_052_841_6, 0.239_314_335_249_683_23),
    (0.953_089_922_969_332, 0.118_463_442_528_094_54),
];

/// The Timoshenko interpolation of one plane at ξ = z/l, DOF order (x1, β1, x2, β2):
/// displacement `N_t`, its slope `dN_t/dz`, rotation `N_r` and its curvature `dN_r/dz`
/// (the interdependent interpolation whose shear strain is constant, Friswell et al. §5.4).
fn timoshenko_shapes(xi: f64, l: f64, p: f64) -> [[f64; 4]; 4] {
    let d = 1.0 + p;
    let (x2, x3) = (xi * xi, xi * xi * xi);
    let nt = [
        (1.0 - 3.0 * x2 + 2.0 * x3 + p * (1.0 - xi)) / d,
        l * (xi - 2.0 * x2 + x3 + 0.5 * p * (xi - x2)) / d,
        (3.0 * x2 - 2.0 * x3 + p * xi) / d,
        l * (-x2 + x3 + 0.5 * p * (x2 - xi)) / d,
    ];
    let dnt = [
        (-6.0 * xi + 6.0 * x2 - p) / (l * d),
        (1.0 - 4.0 * xi + 3.0 * x2 + 0.5 * p * (1.0 - 2.0 * xi)) / d,
        (6.0 * xi - 6.0 * x2 + p) / (l * d),
        (-2.0 * xi + 3.0 * x2 + 0.5 * p * (2.0 * xi - 1.0)) / d,
    ];
    let nr = [
        6.0 * (x2 - xi) / (l * d),
        (1.0 - 4.0 * xi + 3.0 * x2 + p * (1.0 - xi)) / d,
        6.0 * (xi - x2) / (l * d),
        (-2.0 * xi + 3.0 * x2 + p * xi) / d,
    ];
    let dnr = [
        6.0 * (2.0 * xi - 1.0) / (l * l * d),
        (-4.0 + 6.0 * xi - p) / (l * d),
        6.0 * (1.0 - 2.0 * xi) / (l * l * d),
        (-2.0 + 6.0 * xi + p) / (l * d),
    ];
    [nt, dnt, nr, dnr]
}

/// `Σ_g w_g f(ξ_g) a_i a_j` over the Gauss points, for `a = vec(ξ)`.
fn gauss_gram(l: f64, mut f: impl FnMut(f64) -> (f64, [f64; 4])) -> Plane4 {
    let mut out = Plane4::zeros();
    for &(xi, w) in &GAUSS5 {
        let (c, a) = f(xi);
        for i in 0..4 {
            for j in 0..4 {
                out[(i, j)] += w * l * c * a[i] * a[j];
            }
        }
    }
    out
}

/// Section properties derived from a [`ShaftElement`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Section {
    /// Area A, m².
    pub area: f64,
    /// Second moment of area I, m⁴.
    pub inertia: f64,
    /// Cowper's shear coefficient κ (dimensionless).
    pub kappa: f64,
    /// Shear deformation parameter φs = 12EI/(κGAl²) (dimensionless).
    pub phi: f64,
}

impl ShaftElement {
    /// Section properties. Cowper's shear coefficient for a hollow circular section,
    /// `κ = 6(1+ν)(1+m²)² / ((7+6ν)(1+m²)² + (20+12ν)m²)` with `m = d/D`, which reduces to the
    /// paper's `6(1+ν)/(7+6ν)` for a solid shaft.
    pub fn section(&self) -> Section {
        self.section_at(0.5)
    }

    /// The outer and inner diameters at ξ = z/l along the element (linear in z), m.
    pub fn diameters_at(&self, xi: f64) -> (f64, f64) {
        match self.taper {
            None => (self.outer_diameter, self.inner_diameter),
            Some(t) => (
                self.outer_diameter + xi * (t.outer_diameter - self.outer_diameter),
                self.inner_diameter + xi * (t.inner_diameter - self.inner_diameter),
            ),
        }
    }

    /// Section properties at ξ = z/l (a cylinder's are the same everywhere; a cone's `phi`
    /// is that of the section at ξ, over the whole length).
    pub fn section_at(&self, xi: f64) -> Section {
        let (od, id) = self.diameters_at(xi);
        let area = std::f64::consts::PI * (od * od - id * id) / 4.0;
        let inertia = std::f64::consts::PI * (od.powi(4) - id.powi(4)) / 64.0;
        let nu = self.material.poisson();
        let m2 = (id / od).powi(2);
        let a = (1.0 + m2).powi(2);
        let kappa = 6.0 * (1.0 + nu) * a / ((7.0 + 6.0 * nu) * a + (20.0 + 12.0 * nu) * m2);
        let phi = if self.shear {
            12.0 * self.material.e * inertia
                / (kappa * self.material.g * area * self.length * self.length)
        } else {
            0.0
        };
        Section {
            area,
            inertia,
            kappa,
            phi,
        }
    }

    /// Mass of the element, kg (Simpson's rule, exact for the quadratic area of a cone).
    pub fn mass(&self) -> f64 {
        let a = |xi| self.section_at(xi).area;
        self.material.rho * self.length * (a(0.0) + 4.0 * a(0.5) + a(1.0)) / 6.0
    }

    /// The element matrices by Gauss integration of the Timoshenko interpolation over the
    /// varying section (a cone; for a cylinder the same as the closed forms): stiffness,
    /// translational mass, and `∫ρI N_rᵀN_r dz` (rotary inertia, half the gyroscopic).
    fn integrated(&self) -> (Plane4, Plane4, Plane4) {
        let (l, rho, e, g) = (
            self.length,
            self.material.rho,
            self.material.e,
            self.material.g,
        );
        let p = self.section_at(0.5).phi;
        let shapes = |xi| timoshenko_shapes(xi, l, p);
        let bend = gauss_gram(l, |xi| (e * self.section_at(xi).inertia, shapes(xi)[3]));
        let shear = if self.shear {
            gauss_gram(l, |xi| {
                let s = self.section_at(xi);
                let [_, dnt, nr, _] = shapes(xi);
                let gamma = [
                    dnt[0] - nr[0],
                    dnt[1] - nr[1],
                    dnt[2] - nr[2],
                    dnt[3] - nr[3],
                ];
                (s.kappa * g * s.area, gamma)
            })
        } else {
            Plane4::zeros()
        };
        let trans = gauss_gram(l, |xi| (rho * self.section_at(xi).area, shapes(xi)[0]));
        let rot = gauss_gram(l, |xi| (rho * self.section_at(xi).inertia, shapes(xi)[2]));
        (bend + shear, trans, rot)
    }

    /// Stiffness matrix, N/m, N/rad, N·m/rad.
    pub fn stiffness(&self) -> Mat8 {
        if self.taper.is_some() {
            return embed_planes(&self.integrated().0);
        }
        let s = self.section();
        let (l, p) = (self.length, s.phi);
        let c = self.material.e * s.inertia / (l.powi(3) * (1.0 + p));
        let (k1, k2, k3, k4) = (12.0, (4.0 + p) * l * l, (2.0 - p) * l * l, 6.0 * l);
        let plane = Plane4::new(
            k1, k4, -k1, k4, //
            k4, k2, -k4, k3, //
            -k1, -k4, k1, -k4, //
            k4, k3, -k4, k2,
        ) * c;
        embed_planes(&plane)
    }

    /// Mass matrix (translational plus, if enabled, rotary inertia), kg and kg·m².
    pub fn mass_matrix(&self) -> Mat8 {
        if self.taper.is_some() {
            let (_, trans, rot) = self.integrated();
            let mut m = embed_planes(&trans);
            if self.rotary_inertia {
                m += embed_planes(&rot);
            }
            return m;
        }
        let s = self.section();
        let (l, p) = (self.length, s.phi);
        let rho = self.material.rho;
        let ct = rho * s.area * l / (1.0 + p).powi(2);
        let mt1 = 13.0 / 35.0 + 7.0 / 10.0 * p + p * p / 3.0;
        let mt2 = (1.0 / 105.0 + p / 60.0 + p * p / 120.0) * l * l;
        let mt3 = 9.0 / 70.0 + 3.0 / 10.0 * p + p * p / 6.0;
        let mt4 = (11.0 / 210.0 + 11.0 / 120.0 * p + p * p / 24.0) * l;
        let mt5 = (13.0 / 420.0 + 3.0 / 40.0 * p + p * p / 24.0) * l;
        let mt6 = (1.0 / 140.0 + p / 60.0 + p * p / 120.0) * l * l;
        let trans = Plane4::new(
            mt1, mt4, mt3, -mt5, //
            mt4, mt2, mt5, -mt6, //
            mt3, mt5, mt1, -mt4, //
            -mt5, -mt6, -mt4, mt2,
        ) * ct;
        let mut m = embed_planes(&trans);
        if self.rotary_inertia {
            m += embed_planes(&(self.rotation_gram() * (rho * s.inertia)));
        }
        m
    }

    /// `∫ N_r_i N_r_j dz` for the rotation interpolation of the x–z plane (m), the common factor
    /// of the rotary inertia and gyroscopic matrices.
    fn rotation_gram(&self) -> Plane4 {
        let s = self.section();
        let (l, p) = (self.length, s.phi);
        let c = 1.0 / (l * (1.0 + p).powi(2));
        let mr1 = 6.0 / 5.0;
        let mr2 = (2.0 / 15.0 + p / 6.0 + p * p / 3.0) * l * l;
        let mr3 = (-1.0 / 30.0 - p / 6.0 + p * p / 6.0) * l * l;
        let mr4 = (1.0 / 10.0 - p / 2.0) * l;
        Plane4::new(
            mr1, mr4, -mr1, mr4, //
            mr4, mr2, -mr4, mr3, //
            -mr1, -mr4, mr1, -mr4, //
            mr4, mr3, -mr4, mr2,
        ) * c
    }

    /// Gyroscopic matrix per unit spin speed, kg·m² (multiply by Ω in rad/s).
    /// Skew-symmetric; for a rigid disk limit it gives `G[α, β] = +Jp`.
    pub fn gyroscopic(&self) -> Mat8 {
        if !self.rotary_inertia {
            return Mat8::zeros();
        }
        let r = if self.taper.is_some() {
            self.integrated().2 * 2.0
        } else {
            self.rotation_gram() * (2.0 * self.material.rho * self.section().inertia)
        };
        let mut g = Mat8::zeros();
        // G[α_a, β_b] = 2ρI ∫ N_α_a N_β_b dz. With α = −dy/dz the rotation field of the y–z
        // plane is α(z) = N_r · (−y1, α1, −y2, α2), i.e. N_α = −T·N_r, while N_β = N_r.
        for a in 0..4 {
            for b in 0..4 {
                let v = -T_SIGN[a] * r[(a, b)];
                g[(YZ[a], XZ[b])] += v;
                g[(XZ[b], YZ[a])] -= v;
            }
        }
        g
    }
}

/// Embeds an x–z plane matrix into the 8×8 element, with its y–z image `T P T`.
fn embed_planes(p: &Plane4) -> Mat8 {
    let mut m = Mat8::zeros();
    for a in 0..4 {
        for b in 0..4 {
            m[(XZ[a], XZ[b])] = p[(a, b)];
            m[(YZ[a], YZ[b])] = T_SIGN[a] * T_SIGN[b] * p[(a, b)];
        }
    }
    m
}

/// A rigid disk at a node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidDisk {
    /// Mass m, kg.
    pub mass: f64,
    /// Diametral moment of inertia Jd, kg·m².
    pub jd: f64,
    /// Polar moment of inertia Jp, kg·m².
    pub jp: f64,
}

impl RigidDisk {
    /// Mass and inertia properties of a uniform annular disk, from its density (kg/m³), outer and
    /// inner diameters (m) and thickness (m).
    pub fn annulus(rho: f64, outer_diameter: f64, inner_diameter: f64, thickness: f64) -> Self {
        let (ro, ri) = (outer_diameter / 2.0, inner_diameter / 2.0);
        let mass = rho * std::f64::consts::PI * (ro * ro - ri * ri) * thickness;
        let jp = mass * (ro * ro + ri * ri) / 2.0;
        let jd = mass * (3.0 * (ro * ro + ri * ri) + thickness * thickness) / 12.0;
        Self { mass, jd, jp }
    }

    /// Mass matrix `diag(m, m, Jd, Jd)`.
    pub fn mass_matrix(&self) -> Mat4 {
        Mat4::from_diagonal(&SVector::<f64, 4>::new(
            self.mass, self.mass, self.jd, self.jd,
        ))
    }

    /// Gyroscopic matrix per unit spin speed: `G[α, β] = +Jp`, `G[β, α] = −Jp`.
    pub fn gyroscopic(&self) -> Mat4 {
        let mut g = Mat4::zeros();
        g[(2, 3)] = self.jp;
        g[(3, 2)] = -self.jp;
        g
    }
}

/// A 2×2 stiffness or damping matrix on (x, y), N/m or N·s/m.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Coeffs2 {
    /// xx term.
    pub xx: f64,
    /// xy term (force in x per displacement in y).
    pub xy: f64,
    /// yx term (force in y per displacement in x).
    pub yx: f64,
    /// yy term.
    pub yy: f64,
}

impl Coeffs2 {
    /// An isotropic matrix `k·I`.
    pub fn isotropic(k: f64) -> Self {
        Self {
            xx: k,
            xy: 0.0,
            yx: 0.0,
            yy: k,
        }
    }
}

/// The two-node spring pattern `[k −k; −k k]` of one relative coordinate, as used by the bolted
/// joint (paper eqs. 8–10) and by bearings between two rotors.
pub fn two_node_spring(k: f64) -> SMatrix<f64, 2, 2> {
    SMatrix::<f64, 2, 2>::new(k, -k, -k, k)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steel_element(l: f64) -> ShaftElement {
        ShaftElement {
            length: l,
            outer_diameter: 0.05,
            inner_diameter: 0.0,
            material: Material {
                e: 211e9,
                g: 81.2e9,
                rho: 7810.0,
            },
            shear: true,
            rotary_inertia: true,
            taper: None,
        }
    }

    /// The Gauss-integrated Timoshenko interpolation of a cone, given a "cone" whose two ends
    /// are the same, reproduces the closed-form cylinder matrices.
    #[test]
    fn a_cone_with_equal_ends_is_the_closed_form_cylinder() {
        for (l, id) in [(0.25, 0.0), (0.08, 0.03), (0.6, 0.02)] {
            let cyl = ShaftElement {
                inner_diameter: id,
                ..steel_element(l)
            };
            let cone = ShaftElement {
                taper: Some(Taper {
                    outer_diameter: cyl.outer_diameter,
                    inner_diameter: id,
                }),
                ..cyl
            };
            for (a, b) in [
                (cone.stiffness(), cyl.stiffness()),
                (cone.mass_matrix(), cyl.mass_matrix()),
                (cone.gyroscopic(), cyl.gyroscopic()),
            ] {
                assert!(
                    (a - b).norm() <= 1e-12 * b.norm(),
                    "l = {l}: {}",
                    (a - b).norm() / b.norm()
                );
            }
            assert!((cone.mass() - cyl.mass()).abs() < 1e-12 * cyl.mass());
        }
    }

    /// A cone's mass and its rigid-body properties are those of the truncated cone.
    #[test]
    fn a_cones_mass_is_the_truncated_cones() {
        let cone = ShaftElement {
            taper: Some(Taper {
                outer_diameter: 0.1,
                inner_diameter: 0.0,
            }),
            ..steel_element(0.4)
        };
        let (r0, r1, l) = (0.025_f64, 0.05_f64, 0.4_f64);
        let exact = 7810.0 * std::f64::consts::PI * l * (r0 * r0 + r0 * r1 + r1 * r1) / 3.0;
        assert!((cone.mass() - exact).abs() < 1e-12 * exact);
        let m = cone.mass_matrix();
        let mut u = SVector::<f64, 8>::zeros();
        u[0] = 1.0;
        u[4] = 1.0;
        assert!(((u.transpose() * m * u)[(0, 0)] - exact).abs() < 1e-12 * exact);
        let k = cone.stiffness();
        assert!((k - k.transpose()).norm() <= 1e-9 * k.norm());
        assert!(
            (k * u).norm() <= 1e-9 * k.norm(),
            "a rigid translation has no strain energy"
        );
    }

    #[test]
    fn matrices_are_symmetric_and_gyroscopic_skew() {
        let e = steel_element(0.25);
        let (k, m, g) = (e.stiffness(), e.mass_matrix(), e.gyroscopic());
        assert!((k - k.transpose()).norm() <= 1e-9 * k.norm());
        assert!((m - m.transpose()).norm() <= 1e-12 * m.norm());
        assert!((g + g.transpose()).norm() <= 1e-12 * g.norm());
    }

    #[test]
    fn translational_mass_sums_to_element_mass() {
        // A rigid translation in x (x1 = x2 = 1, no rotation) has kinetic-energy mass ρAl.
        let e = ShaftElement {
            rotary_inertia: false,
            ..steel_element(0.3)
        };
        let m = e.mass_matrix();
        let mut u = SVector::<f64, 8>::zeros();
        u[0] = 1.0;
        u[4] = 1.0;
        let mass = (u.transpose() * m * u)[(0, 0)];
        assert!((mass - e.mass()).abs() < 1e-12 * e.mass());
        let mut v = SVector::<f64, 8>::zeros();
        v[1] = 1.0;
        v[5] = 1.0;
        let mass_y = (v.transpose() * m * v)[(0, 0)];
        assert!((mass_y - e.mass()).abs() < 1e-12 * e.mass());
    }

    #[test]
    fn rigid_body_motions_have_no_strain_energy() {
        let e = steel_element(0.2);
        let k = e.stiffness();
        let l = e.length;
        // Rigid rotation in the x–z plane: x = β0 z, β = β0.
        let mut u = SVector::<f64, 8>::zeros();
        u[3] = 1.0;
        u[4] = l;
        u[7] = 1.0;
        assert!((k * u).norm() < 1e-6 * k.norm());
        // Rigid rotation in the y–z plane: y = −α0 z, α = α0.
        let mut v = SVector::<f64, 8>::zeros();
        v[2] = 1.0;
        v[5] = -l;
        v[6] = 1.0;
        assert!((k * v).norm() < 1e-6 * k.norm());
    }

    #[test]
    fn shaft_gyroscopic_has_the_disk_sign() {
        // A rigidly tilting element (α = α0, β = β0 uniform) must act like a disk of polar
        // inertia ρ·2I·l: G[α, β] summed over the element = +Jp.
        let e = steel_element(0.2);
        let g = e.gyroscopic();
        let l = e.length;
        let mut ua = SVector::<f64, 8>::zeros(); // uniform α: y = −α z
        ua[2] = 1.0;
        ua[5] = -l;
        ua[6] = 1.0;
        let mut ub = SVector::<f64, 8>::zeros(); // uniform β: x = β z
        ub[3] = 1.0;
        ub[4] = l;
        ub[7] = 1.0;
        let coupling = (ua.transpose() * g * ub)[(0, 0)];
        let jp = e.material.rho * 2.0 * e.section().inertia * l;
        assert!((coupling - jp).abs() < 1e-9 * jp, "{coupling} vs {jp}");
        let disk = RigidDisk {
            mass: 1.0,
            jd: 1.0,
            jp: 1.0,
        }
        .gyroscopic();
        assert!(disk[(2, 3)] > 0.0);
    }

    #[test]
    fn cowper_reduces_to_paper_form_for_solid_shafts() {
        let e = steel_element(0.1);
        let nu = e.material.poisson();
        let s = e.section();
        assert!((s.kappa - 6.0 * (1.0 + nu) / (7.0 + 6.0 * nu)).abs() < 1e-14);
    }

    #[test]
    fn annular_disk_inertia() {
        let d = RigidDisk::annulus(7810.0, 0.28, 0.05, 0.07);
        // Friswell Example 5.9.1 quotes about 32.6 kg and Jp 0.33 kg·m² for this disk.
        assert!((d.mass - 32.58).abs() < 0.05, "{}", d.mass);
        assert!((d.jp - 0.3294).abs() < 0.002, "{}", d.jp);
    }
}
