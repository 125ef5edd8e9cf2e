//! The full-vehicle model: a sprung body in six degrees of freedom on four unsprung masses,
//! four spinning wheels with relaxed Magic Formula tires, a rear-wheel-drive driveline with a
//! clutch, brakes, aerodynamic drag and rolling resistance.
//!
//! # Degrees of freedom and state (all SI, ISO 8855 axes: x forward, y left, z up)
//! - Planar motion of the whole car, shared by body and wheels: position `x, y` of the static
//!   CoG in the ground frame, heading `psi`, and in the heading frame the velocities `vx, vy`
//!   and the yaw rate `r` (3 DOF).
//! - The sprung body relative to the heading frame: heave `z` of its CoG, roll `phi` (right
//!   side down positive) about the roll axis through the front and rear roll centres, pitch
//!   `theta` (nose down positive) about a lateral axis at `pitch_centre_height` (3 DOF); with
//!   the planar motion that makes the body's 6 DOF.
//! - Four unsprung masses moving vertically, `zu[i]` from static (4 DOF); each sits on a
//!   vertical tire spring and damper (the tire compliance).
//! - Four wheel spins `omega[i]` (4 DOF).
//! - Eight tire relaxation states (longitudinal slip `kappa'` and `tan(alpha')` per wheel), the
//!   engine speed while the clutch slips, and the brake pressure lag.
//!
//! 14 mechanical DOF in all, the structure of the 14-DOF handling models of Shim and Ghike
//! (2007, "Understanding the limitations of different vehicle models for roll dynamics
//! studies", Vehicle System Dynamics 45(3)) and Kiencke and Nielsen (2005, "Automotive Control
//! Systems", ch. 7).
//!
//! # Equations
//! With `M` the total mass, `ms` the sprung mass, `mu_i` the unsprung corner masses, `ax, ay`
//! the heading-frame accelerations of the static CoG (`ax = vx' - vy r`, `ay = vy' + vx r`),
//! `ex` and `ey` the heights of the sprung CoG above the pitch and roll axes and
//! `hs` its height above the ground:
//! - planar: `M ax + ms ex (theta'' cos(theta) - theta'^2 sin(theta)) = sum Fx - F_drag`,
//!   `M ay - ms ey (phi'' cos(phi) - phi'^2 sin(phi)) = sum Fy`, `Iz r' = sum (x_i Fy_i - y_i Fx_i)`;
//! - sprung body about its own CoG, loaded at each corner by the suspension force (spring with
//!   preload, damper, anti-roll bar, bump and rebound stops) and by the link forces: the
//!   horizontal tire force less the unsprung inertia, `L_i = F_i - mu_i a`, acts at the
//!   ground with a vertical "jacking" component fixed by the suspension geometry (a line to the
//!   roll centre in front view, `-side * 2 h_rc / track * L_y`; a line whose slope carries the
//!   `anti_pitch` fraction of the axle's pitch moment in side view). The lever arms follow the
//!   CoG as it shifts by `-ey sin(phi)` and `ex sin(theta)`, which produces the destabilising
//!   `ms g ey sin(phi)` and `ms g ex sin(theta)` moments. Roll, pitch and the planar
//!   accelerations are solved together (two 2x2 systems: lateral-roll and longitudinal-pitch);
//! - heave `ms z'' = sum(suspension + jacking) - ms g`;
//! - unsprung `mu_i zu_i'' = Fz_i - (suspension + jacking)_i - mu_i g + (unsprung inertia couple)`,
//!   with `Fz_i = max(0, kz (d0_i - zu_i) - cz zu_i')` (lift-off guard);
//! - wheels `Iw omega' = T_drive - r_e Fx - T_brake - T_roll`, with the rear wheels coupled
//!   to each other and to the engine inertia through the open differential when the clutch is
//!   locked;
//! - tire relaxation (Pacejka 2006, "Tire and Vehicle Dynamics", §7.2 and §8.3):
//!   `sigma_k kappa'' + |vx_w| kappa' = omega r_e - vx_w`, `sigma_a t' + |vx_w| t' = -vy_w`, and
//!   the Magic Formula is evaluated at the relaxed slips plus a low-speed damping term on the
//!   carcass deflection rate, `kappa' + w(v) (c_x / C_kappa) (omega r_e - vx_w - |vx_w| kappa')`
//!   (MF-Tyre's low-speed damping, Pacejka 2006 §8.7), which damps the tire springs at
//!   standstill, vanishes in steady state, and is faded out by [`LOW_SPEED`] with
//!   `w(v) = (1 - (v / LOW_SPEED)^2)^2` so that it never speeds up the relaxation at speed.
//!
//! At low speed the relaxed slips are carcass deflections (`u = sigma kappa'`) and cannot
//! exceed the deflection at which the contact patch slides, `u_max = mu D / (C_kappa / sigma)`
//! (Bernard and Clover 1995, "Tire modeling for low-speed and high-speed calculations",
//! SAE 950311): the bound on the slip states rises smoothly from `mu D / C_kappa` at rest to
//! the full range at 5 m/s, so a spinning or locked wheel near
//! standstill stores no spurious spring energy.
//!
//! The steering wheel turns the front wheels through the steering ratio, with the kinematic
//! Ackermann angles blended by `steering.ackermann`, plus the static toe of each wheel and the
//! roll steer of each axle (`roll_understeer`, Gillespie 1992 §8). Not
//! modelled (documented simplifications): camber, aligning torque, steering compliance,
//! roll steer, aerodynamic lift, road unevenness (the road is flat), differential friction.
//! The effective rolling radius follows MF-Swift's load dependence ([`RollingRadius`], Pacejka
//! 2012 §9.2): about a tenth of a change in tire deflection shows in it near the nominal load.
//!
//! # Integration
//! Fixed step [`DT`] = 1 ms, semi-implicit (symplectic) Euler: forces from the state at `t`,
//! velocities updated first, positions with the new velocities. The stiff parts are implicit:
//! the relaxation decay `|vx| / sigma` (exact for a first-order lag), the carcass damping in
//! the wheel-spin equation (linearised), and brake and rolling-resistance torques, which are
//! Coulomb friction: a wheel whose speed would change sign within a step sticks at zero
//! (no chatter at standstill). With relaxation the wheel-spin mode has a finite frequency
//! (about 35-50 Hz), so the 4650/v stiffness of the slip equation never appears and the model
//! runs from standstill to top speed at the same step.

use super::drivetrain::{total_ratio, Engine};
use super::fastmath;
use super::lanes::{Lanes, Real, Scalar4};
use super::params::{RollingRadius, VehicleError, VehicleParams};
use super::tire::TireModel;

/// The fixed integration step \[s\].
pub const DT: f64 = 1e-3;

/// Largest magnitude of the relaxed slip states at speed (100 % slip plus margin).
const SLIP_STATE_LIMIT: f64 = 1.5;
/// Speed above which the relaxed slips may take any value up to [`SLIP_STATE_LIMIT`]; below
/// it their bound falls smoothly to the sliding limit of the carcass deflection \[m/s\].
const DEFLECTION_LIMIT_SPEED: f64 = 5.0;
/// Speed by which the tire's low-speed damping has faded out \[m/s\].
pub const LOW_SPEED: f64 = 4.0;
/// Speed below which slip and slip angle are logged with this floor in the denominator \[m/s\].
pub const SLIP_SPEED_FLOOR: f64 = 1.0;

/// Driver inputs for one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Inputs {
    /// Steering-wheel angle, positive to the left \[rad\].
    pub steering_wheel: f64,
    /// Accelerator pedal 0..1 \[-\].
    pub throttle: f64,
    /// Brake pedal 0..1 \[-\].
    pub brake: f64,
    /// Selected gear: 0 neutral, 1.. forward.
    pub gear: u8,
    /// Clutch engagement 0 (pedal down, open) .. 1 (released, full capacity) \[-\].
    pub clutch: f64,
}

/// The state vector (see the module documentation).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct State {
    /// Time \[s\].
    pub t: f64,
    /// Static-CoG position, ground frame \[m\].
    pub x: f64,
    /// Static-CoG position, ground frame \[m\].
    pub y: f64,
    /// Heading \[rad\].
    pub psi: f64,
    /// Longitudinal velocity, heading frame \[m/s\].
    pub vx: f64,
    /// Lateral velocity, heading frame \[m/s\].
    pub vy: f64,
    /// Yaw rate \[rad/s\].
    pub yaw_rate: f64,
    /// Sprung-CoG heave from static \[m\].
    pub z: f64,
    /// Roll angle \[rad\].
    pub roll: f64,
    /// Pitch angle \[rad\].
    pub pitch: f64,
    /// Heave velocity \[m/s\].
    pub vz: f64,
    /// Roll rate \[rad/s\].
    pub roll_rate: f64,
    /// Pitch rate \[rad/s\].
    pub pitch_rate: f64,
    /// Unsprung vertical displacements from static, FL FR RL RR \[m\].
    pub zu: [f64; 4],
    /// Unsprung vertical velocities \[m/s\].
    pub vzu: [f64; 4],
    /// Wheel spin speeds \[rad/s\].
    pub omega: [f64; 4],
    /// Relaxed longitudinal slips (positive driving) \[-\].
    pub kappa: [f64; 4],
    /// Relaxed lateral slips, tan of the slip angle \[-\].
    pub tan_alpha: [f64; 4],
    /// Engine speed \[rad/s\].
    pub engine_speed: f64,
    /// True while the clutch is locked (engine rigidly coupled to the rear wheels).
    pub clutch_locked: bool,
    /// Brake pressure as a fraction of the full-pedal pressure \[-\].
    pub brake_level: f64,
    /// Distance travelled \[m\].
    pub distance: f64,
}

impl State {
    /// True when every number in the state is finite.
    pub fn is_finite(&self) -> bool {
        let scalars = [
            self.t,
            self.x,
            self.y,
            self.psi,
            self.vx,
            self.vy,
            self.yaw_rate,
            self.z,
            self.roll,
            self.pitch,
            self.vz,
            self.roll_rate,
            self.pitch_rate,
            self.engine_speed,
            self.brake_level,
            self.distance,
        ];
        scalars.iter().all(|v| v.is_finite())
            && [self.zu, self.vzu, self.omega, self.kappa, self.tan_alpha]
                .iter()
                .flatten()
                .all(|v| v.is_finite())
    }
}

/// Everything observable at one instant: the state plus forces, accelerations and inputs,
/// evaluated consistently at the start of a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Outputs {
    /// Time \[s\].
    pub t: f64,
    /// CoG position \[m\].
    pub x: f64,
    /// CoG position \[m\].
    pub y: f64,
    /// Sprung heave \[m\].
    pub z: f64,
    /// Distance travelled \[m\].
    pub distance: f64,
    /// Heading \[rad\].
    pub psi: f64,
    /// Yaw rate \[rad/s\].
    pub yaw_rate: f64,
    /// Roll angle \[rad\].
    pub roll: f64,
    /// Pitch angle \[rad\].
    pub pitch: f64,
    /// Roll rate \[rad/s\].
    pub roll_rate: f64,
    /// Pitch rate \[rad/s\].
    pub pitch_rate: f64,
    /// Longitudinal velocity \[m/s\].
    pub vx: f64,
    /// Lateral velocity \[m/s\].
    pub vy: f64,
    /// Speed over ground \[m/s\].
    pub speed: f64,
    /// Accelerometer, body x \[m/s^2\].
    pub ax: f64,
    /// Accelerometer, body y \[m/s^2\].
    pub ay: f64,
    /// Accelerometer, body z \[m/s^2\].
    pub az: f64,
    /// Kinematic road-plane acceleration, heading x \[m/s^2\].
    pub ax_road: f64,
    /// Kinematic road-plane acceleration, heading y \[m/s^2\].
    pub ay_road: f64,
    /// Body sideslip angle \[rad\].
    pub beta: f64,
    /// Steering-wheel angle \[rad\].
    pub delta_sw: f64,
    /// Road-wheel angles FL FR RL RR \[rad\].
    pub delta: [f64; 4],
    /// Accelerator pedal \[-\].
    pub throttle: f64,
    /// Brake pedal \[-\].
    pub brake: f64,
    /// Selected gear \[-\].
    pub gear: f64,
    /// Engine speed \[rad/s\].
    pub engine_speed: f64,
    /// Engine torque \[N m\].
    pub engine_torque: f64,
    /// Tire longitudinal forces, wheel frame \[N\].
    pub fx: [f64; 4],
    /// Tire lateral forces, wheel frame \[N\].
    pub fy: [f64; 4],
    /// Tire vertical forces \[N\].
    pub fz: [f64; 4],
    /// Wheel slip, paper eq. 3 \[-\].
    pub slip: [f64; 4],
    /// Slip angles \[rad\].
    pub alpha: [f64; 4],
    /// Wheel spin speeds \[rad/s\].
    pub omega: [f64; 4],
    /// Effective rolling radii \[m\].
    pub r_eff: [f64; 4],
}

/// Quantities derived once from the parameters.
#[derive(Debug, Clone)]
struct Consts {
    m: f64,
    ms: f64,
    g: f64,
    mu_c: [f64; 4],
    mu_tot: f64,
    xw: [f64; 4],
    yw: [f64; 4],
    xs: f64,
    hs0: f64,
    ex: f64,
    ey: f64,
    acc_hx: f64,
    acc_hy: f64,
    ixs: f64,
    iys: f64,
    ks: [f64; 4],
    cs: [f64; 4],
    karb: [f64; 2],
    bump: [f64; 4],
    rebound: [f64; 4],
    stop: [f64; 4],
    f0: [f64; 4],
    defl0: [f64; 4],
    defl_ref: f64,
    rolling: RollingRadius,
    track: [f64; 2],
    jr: [f64; 4],
    jp: [f64; 4],
    kz: f64,
    cz: f64,
    r0: f64,
    iw: [f64; 4],
    cdx: f64,
    cdy: f64,
    rr0: f64,
    rr2: f64,
    toe: [f64; 4],
    brake_max: [f64; 4],
    aero: f64,
    steer_ratio: f64,
    steer_max: f64,
    ackermann: f64,
    wheelbase: f64,
    final_eff: f64,
    clutch_cap: f64,
    roll_steer: [f64; 4],
    inv_track: [f64; 2],
    inv_iz: f64,
    inv_ms: f64,
    inv_mu_c: [f64; 4],
    brake_gain: f64,
    dt_sigma_x: f64,
    dt_sigma_y: f64,
    /// Corner x positions relative to the sprung CoG, `xw - xs` \[m\].
    lx: [f64; 4],
    /// `sum lx jp mu_c`, the unsprung part of the pitch coupling \[kg m\].
    cp0: f64,
    /// `sum yw jr mu_c`, the unsprung part of the roll coupling \[kg m\].
    cr0: f64,
    /// Anti-roll rate of each corner's axle \[N/m\].
    karb4: [f64; 4],
    /// Vertical force on each unsprung mass per m/s^2 of lateral acceleration, from its own
    /// inertia through the roll-centre link: `side 2 mu_c rw / track` \[kg\].
    lat_couple: [f64; 4],
    /// The same per m/s^2 of longitudinal acceleration through the axle: `+-mu_tot rw / (2 l)`,
    /// plus at the front \[kg\].
    lon_couple: [f64; 4],
}

impl Consts {
    /// Effective rolling radius at tire deflection `defl` \[m\], of one wheel or of four in
    /// lanes: [`RollingRadius::radius`] with the hot path's `atan` (absolute error below
    /// 2e-15 rad, below 1e-16 m here).
    #[inline(always)]
    fn rolling_radius<T: Real>(&self, defl: T) -> T {
        self.rolling
            .radius_with(self.r0, defl, self.defl_ref, fastmath::atan)
    }
}

/// One simulated car: parameters, derived constants, tire and engine lookups and the state.
#[derive(Debug, Clone)]
pub struct Vehicle {
    params: VehicleParams,
    k: Consts,
    tire: TireModel,
    engine: Engine,
    mu: f64,
    /// `1 / mu`.
    inv_mu: f64,
    state: State,
    /// Last steering-wheel input and its two front Ackermann angles (recomputed on change).
    steer_cache: (f64, f64, f64),
    /// Steps taken (the time is `steps / 1000` s exactly, without accumulated rounding).
    steps: u64,
    /// The full-load curve interval of the last engine-torque lookup (a search hint).
    engine_hint: usize,
    /// Static effective rolling radii \[m\] (the driver asks for them every control period).
    re_static: [f64; 4],
}

impl Vehicle {
    /// A car at rest on level ground in static equilibrium, on a road of friction scale `mu`
    /// (1 = the dry road of the tire data). Validates the parameters.
    pub fn new(params: &VehicleParams, mu: f64) -> Result<Self, VehicleError> {
        params.validate()?;
        if !(mu.is_finite() && (0.05..=1.5).contains(&mu)) {
            return Err(VehicleError::Invalid {
                origin: "road".into(),
                key: "friction".into(),
                value: mu,
                unit: "-".into(),
                expected: "a road friction scale from 0.05 to 1.5 (1 = dry asphalt)".into(),
            });
        }
        let p = params;
        let l = p.wheelbase;
        let muf = p.front.unsprung_mass;
        let mur = p.rear.unsprung_mass;
        let ms = p.sprung_mass();
        let fz0 = p.static_wheel_loads();
        let kz = p.tire.vertical_stiffness;
        let defl0 = fz0.map(|f| f / kz);
        let r0 = p.tire.radius;
        let rw = defl0.map(|d| r0 - d);
        let mu_c = [muf, muf, mur, mur];
        let xw = [p.lf, p.lf, -p.lr, -p.lr];
        let yw = [
            p.track_front / 2.0,
            -p.track_front / 2.0,
            p.track_rear / 2.0,
            -p.track_rear / 2.0,
        ];
        let side = [1.0, -1.0, 1.0, -1.0];
        // Sprung CoG: the total CoG is the origin.
        let xs = -(2.0 * muf * p.lf - 2.0 * mur * p.lr) / ms;
        let hs0 = (p.mass * p.h_cog - (0..4).map(|i| mu_c[i] * rw[i]).sum::<f64>()) / ms;
        let hrc = [p.front.roll_centre_height, p.rear.roll_centre_height];
        let roll_axis = |x: f64| hrc[1] + (hrc[0] - hrc[1]) * (x + p.lr) / l;
        let track = [p.track_front, p.track_rear];
        let axles = [&p.front, &p.rear];
        let ax_of = |i: usize| i / 2;
        let jr = std::array::from_fn(|i| -side[i] * 2.0 * hrc[ax_of(i)] / track[ax_of(i)]);
        let jp = [
            -p.front.anti_pitch * hs0 / (p.lf - xs),
            -p.front.anti_pitch * hs0 / (p.lf - xs),
            p.rear.anti_pitch * hs0 / (p.lr + xs),
            p.rear.anti_pitch * hs0 / (p.lr + xs),
        ];
        let bs = p.brakes.front_share;
        let bmax = p.brakes.max_torque;
        let toe = [
            -p.front.toe_in,
            p.front.toe_in,
            -p.rear.toe_in,
            p.rear.toe_in,
        ];
        let lx = xw.map(|x| x - xs);
        // Summed in the order the step used to sum them (the same bits).
        let (mut cp0, mut cr0) = (0.0, 0.0);
        for i in 0..4 {
            cp0 += lx[i] * jp[i] * mu_c[i];
            cr0 += yw[i] * jr[i] * mu_c[i];
        }
        let k = Consts {
            m: p.mass,
            ms,
            g: p.g,
            mu_c,
            mu_tot: 2.0 * (muf + mur),
            xw,
            yw,
            xs,
            hs0,
            ex: hs0 - p.pitch_centre_height,
            ey: hs0 - roll_axis(xs),
            acc_hx: p.h_cog - p.pitch_centre_height,
            acc_hy: p.h_cog - roll_axis(0.0),
            ixs: p.inertia_roll,
            iys: p.inertia_pitch,
            ks: std::array::from_fn(|i| axles[ax_of(i)].spring_rate),
            cs: std::array::from_fn(|i| axles[ax_of(i)].damping),
            karb: [p.front.anti_roll_rate, p.rear.anti_roll_rate],
            bump: std::array::from_fn(|i| axles[ax_of(i)].bump_travel),
            rebound: std::array::from_fn(|i| axles[ax_of(i)].rebound_travel),
            stop: std::array::from_fn(|i| axles[ax_of(i)].stop_rate),
            f0: std::array::from_fn(|i| fz0[i] - mu_c[i] * p.g),
            defl0,
            defl_ref: p.mass * p.g / (4.0 * kz),
            rolling: p.tire.rolling_radius,
            track,
            jr,
            jp,
            kz,
            cz: p.tire.vertical_damping,
            r0,
            iw: [
                p.front.wheel_inertia,
                p.front.wheel_inertia,
                p.rear.wheel_inertia,
                p.rear.wheel_inertia,
            ],
            cdx: p.tire.low_speed_damping_long,
            cdy: p.tire.low_speed_damping_lat,
            rr0: p.tire.rolling_resistance,
            rr2: p.tire.rolling_resistance_v2,
            toe,
            brake_max: [
                bmax * bs / 2.0,
                bmax * bs / 2.0,
                bmax * (1.0 - bs) / 2.0,
                bmax * (1.0 - bs) / 2.0,
            ],
            aero: 0.5 * p.aero.air_density * p.aero.drag_coefficient * p.aero.frontal_area,
            steer_ratio: p.steering.ratio,
            steer_max: p.steering.max_road_wheel_angle,
            ackermann: p.steering.ackermann,
            wheelbase: l,
            final_eff: p.driveline.efficiency,
            clutch_cap: p.driveline.clutch_capacity,
            roll_steer: [
                -p.front.roll_understeer,
                -p.front.roll_understeer,
                p.rear.roll_understeer,
                p.rear.roll_understeer,
            ],
            inv_track: [1.0 / p.track_front, 1.0 / p.track_rear],
            inv_iz: 1.0 / p.inertia_yaw,
            inv_ms: 1.0 / ms,
            inv_mu_c: mu_c.map(|m| 1.0 / m),
            brake_gain: DT / (p.brakes.time_constant + DT),
            dt_sigma_x: DT / p.tire.relaxation_long,
            dt_sigma_y: DT / p.tire.relaxation_lat,
            lx,
            cp0,
            cr0,
            karb4: [
                p.front.anti_roll_rate,
                p.front.anti_roll_rate,
                p.rear.anti_roll_rate,
                p.rear.anti_roll_rate,
            ],
            lat_couple: std::array::from_fn(|i| side[i] * 2.0 * mu_c[i] * rw[i] / track[ax_of(i)]),
            lon_couple: std::array::from_fn(|i| {
                let sign = if i < 2 { 1.0 } else { -1.0 };
                sign * (muf + mur) * rw[i] / l
            }),
        };
        let engine = Engine::new(&p.engine);
        let state = State {
            engine_speed: engine.idle_speed(),
            ..State::default()
        };
        let mut v = Vehicle {
            params: p.clone(),
            k,
            tire: TireModel::new(p.tire.pacejka),
            engine,
            mu,
            inv_mu: 1.0 / mu,
            state,
            steer_cache: (0.0, 0.0, 0.0),
            steps: 0,
            engine_hint: 1,
            re_static: [0.0; 4],
        };
        v.re_static = std::array::from_fn(|i| v.k.rolling_radius(v.k.defl0[i]));
        let (dl, dr) = v.ackermann(0.0);
        v.steer_cache = (0.0, dl, dr);
        Ok(v)
    }

    /// The parameters this car was built from.
    pub fn params(&self) -> &VehicleParams {
        &self.params
    }

    /// The current state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Mutable access to the state (for initial conditions; keep it physical).
    pub fn state_mut(&mut self) -> &mut State {
        &mut self.state
    }

    /// The road friction scale.
    pub fn friction(&self) -> f64 {
        self.mu
    }

    /// The tire model.
    pub fn tire(&self) -> &TireModel {
        &self.tire
    }

    /// The engine model.
    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    /// Total roll stiffness of the suspension, springs and anti-roll bars of both axles,
    /// `sum_axle (k_s t^2 / 2 + k_arb t^2)` \[N m/rad\].
    pub fn roll_stiffness(&self) -> f64 {
        let k = &self.k;
        (0..2)
            .map(|a| {
                0.5 * k.ks[2 * a] * k.track[a] * k.track[a] + k.karb[a] * k.track[a] * k.track[a]
            })
            .sum()
    }

    /// Quasi-static suspension roll gradient (body relative to the wheels)
    /// `ms ey (1 + g r_t) / (K_roll - ms g ey)` \[rad per m/s^2\] (Gillespie 1992, §8 "roll
    /// rate"), with `ey` the sprung CoG height above the roll axis and `r_t = M h / K_t` the
    /// roll of the tires under the whole lateral transfer (`K_t = sum k_z t^2 / 2`), whose
    /// gravity moment the suspension carries too.
    pub fn roll_gradient(&self) -> f64 {
        let k = &self.k;
        let tire_roll =
            k.m * self.params.h_cog / (0.5 * k.kz * (k.track[0].powi(2) + k.track[1].powi(2)));
        k.ms * k.ey * (1.0 + k.g * tire_roll) / (self.roll_stiffness() - k.ms * k.g * k.ey)
    }

    /// Understeer gradient of the linear single-track model from the same parameters
    /// \[rad per m/s^2\]: the tire part `m/l (lr/C_f - lf/C_r)` with the axle cornering
    /// stiffnesses at the static loads (Milliken and Milliken 1995, ch. 5; Gillespie 1992,
    /// §6) plus the roll-steer part `(e_f + e_r) d roll / d ay` (Gillespie 1992, §8). Load
    /// transfer, combined slip and drive forces add to it at higher lateral acceleration.
    pub fn linear_understeer_gradient(&self) -> f64 {
        let p = &self.params;
        let fz = p.static_wheel_loads();
        let cf = 2.0 * self.tire.coefficients(fz[0]).ky;
        let cr = 2.0 * self.tire.coefficients(fz[2]).ky;
        let tires = p.mass / p.wheelbase * (p.lr / cf - p.lf / cr);
        // Roll steer acts on the suspension roll.
        let roll_steer = (p.front.roll_understeer + p.rear.roll_understeer) * self.roll_gradient();
        tires + roll_steer
    }

    /// Static effective rolling radius of wheel `i` \[m\].
    pub fn static_rolling_radius(&self, i: usize) -> f64 {
        self.re_static[i]
    }

    /// Puts the car in steady straight-line motion at `speed` \[m/s\] in `gear` (0 for
    /// neutral): wheels rolling freely, clutch locked when the engine turns above idle.
    pub fn set_rolling(&mut self, speed: f64, gear: u8) {
        let s = &mut self.state;
        s.vx = speed;
        for i in 0..4 {
            s.omega[i] = speed / self.re_static[i];
            s.kappa[i] = 0.0;
            s.tan_alpha[i] = 0.0;
        }
        let it = total_ratio(&self.params.driveline, gear);
        let we = it * 0.5 * (s.omega[2] + s.omega[3]);
        if it > 0.0 && we >= self.engine.idle_speed() {
            s.engine_speed = we;
            s.clutch_locked = true;
        } else {
            s.engine_speed = self.engine.idle_speed();
            s.clutch_locked = false;
        }
    }

    /// Front-left and front-right steer angles from the steering system alone (ratio, full-lock
    /// clamp, Ackermann blend) for a steering-wheel angle \[rad\].
    pub fn ackermann(&self, steering_wheel: f64) -> (f64, f64) {
        let k = &self.k;
        let dm = (steering_wheel / k.steer_ratio).clamp(-k.steer_max, k.steer_max);
        if dm.abs() < 1e-9 || k.ackermann == 0.0 {
            return (dm, dm);
        }
        // The polynomial functions (errors below 1e-12): the driver moves the wheel every
        // 10 ms, and the C library's tan and atan cost more than the rest of this.
        let (sn, cs) = fastmath::sin_cos(dm);
        let t = sn / cs;
        let l = k.wheelbase;
        let h = 0.5 * k.track[0] * t;
        let al = fastmath::atan(l * t / (l - h));
        let ar = fastmath::atan(l * t / (l + h));
        (dm + k.ackermann * (al - dm), dm + k.ackermann * (ar - dm))
    }

    /// The four road-wheel angles FL, FR, RL, RR \[rad\] for a steering-wheel angle at the
    /// current suspension roll: Ackermann, static toe and roll steer.
    pub fn wheel_angles(&self, steering_wheel: f64) -> [f64; 4] {
        let (dl, dr) = self.ackermann(steering_wheel);
        wheel_angles(&self.k, dl, dr, suspension_roll(&self.k, &self.state))
    }

    /// Advances the car by one step [`DT`] under `inp`. When `out` is given it receives the
    /// observables at the start of the step (state, forces and accelerations at the same time).
    ///
    /// The per-wheel arithmetic (suspension, tires, wheel speeds, relaxation) runs in four
    /// lanes ([`super::lanes`]). On x86-64 processors with AVX2 the step runs in a copy
    /// compiled for AVX2 whose lanes are one vector register; elsewhere the lanes are arrays.
    /// Both copies perform the same IEEE operations in the same order (Rust never contracts
    /// `a * b + c` into a fused multiply-add on its own), so they give bit-identical results;
    /// a unit test checks it.
    #[inline]
    pub fn step(&mut self, inp: &Inputs, out: Option<&mut Outputs>) {
        #[cfg(target_arch = "x86_64")]
        if crate::simd::Avx2Fma::detect().is_some() {
            // SAFETY: the processor supports AVX2 (the detection just above).
            unsafe { self.step_avx2(inp, out) };
            return;
        }
        self.step_portable(inp, out)
    }

    /// [`Vehicle::step`] compiled for AVX2, its lanes in vector registers.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn step_avx2(&mut self, inp: &Inputs, out: Option<&mut Outputs>) {
        self.step_lanes::<super::lanes::Avx4>(inp, out)
    }

    /// [`Vehicle::step`] for any processor.
    fn step_portable(&mut self, inp: &Inputs, out: Option<&mut Outputs>) {
        self.step_lanes::<Scalar4>(inp, out)
    }

    /// The step itself, its per-wheel arithmetic in the lanes `L` (inlined into both copies).
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // per-wheel arrays are indexed side by side
    fn step_lanes<L: Lanes>(&mut self, inp: &Inputs, out: Option<&mut Outputs>) {
        if inp.steering_wheel != self.steer_cache.0 {
            let (dl, dr) = self.ackermann(inp.steering_wheel);
            self.steer_cache = (inp.steering_wheel, dl, dr);
        }
        let k = &self.k;
        let dt = DT;
        let s = &mut self.state;
        let mu = self.mu;
        let c = L::splat;
        let zero = c(0.0);

        // --- Suspension -----------------------------------------------------------------
        // Roll, pitch and heading side by side: the same values as `fastmath::sin_cos` of each.
        let psi = if s.psi.abs() <= std::f64::consts::PI {
            s.psi
        } else {
            fastmath::reduce(s.psi)
        };
        let (sines, cosines) = fastmath::sin_cos_lanes(L::new([s.roll, s.pitch, psi, 0.0]));
        let ([sphi, sth, spsi, _], [cphi, cth, cpsi, _]) = (sines.to_array(), cosines.to_array());
        let yw = L::new(k.yw);
        let xw = L::new(k.xw);
        let lx = L::new(k.lx);
        let zu = L::new(s.zu);
        let vzu = L::new(s.vzu);
        let zc = c(s.z) + yw * c(sphi) - lx * c(sth);
        let vzc = c(s.vz) + yw * c(cphi) * c(s.roll_rate) - lx * c(cth) * c(s.pitch_rate);
        let ext = zc - zu;
        let f = L::new(k.f0) - L::new(k.ks) * ext - L::new(k.cs) * (vzc - vzu);
        // Bump and rebound stops (at most one of the two terms is non-zero).
        let stop = L::new(k.stop);
        let bump = stop * (-L::new(k.bump) - ext).max(zero);
        let rebound = stop * (ext - L::new(k.rebound)).max(zero);
        // Anti-roll bars: the partner's extension on the same axle, `karb (e_i - e_partner)`,
        // pushes this corner down and the partner up by the same force.
        let arb = L::new(k.karb4) * (ext - ext.swap_pairs());
        let fs = f + bump - rebound - arb;

        // --- Steering (Ackermann, toe, roll steer on the suspension roll of each axle) ------
        let e = ext.to_array();
        let susp_roll = [
            (e[0] - e[1]) * k.inv_track[0],
            (e[2] - e[3]) * k.inv_track[1],
        ];
        let delta = wheel_angles(k, self.steer_cache.1, self.steer_cache.2, susp_roll);
        let (sin_d, cos_d) = fastmath::sin_cos_lanes(L::new(delta));

        let (u, v, r) = (s.vx, s.vy, s.yaw_rate);
        let speed = (u * u + v * v).sqrt();

        // --- Tires ----------------------------------------------------------------------
        let defl = L::new(k.defl0) - zu;
        let load = (c(k.kz) * defl - c(k.cz) * vzu).max(zero);
        let on = defl.gt(zero);
        let fz = L::select(on, load, zero);
        let re = k.rolling_radius(defl);
        let vxc = c(u) - c(r) * yw;
        let vyc = c(v) + c(r) * xw;
        let vxw = vxc * cos_d + vyc * sin_d;
        let vyw = -vxc * sin_d + vyc * cos_d;
        let avx = vxw.abs();
        let co = self.tire.coefficients_lanes(fz);
        let omega = L::new(s.omega);
        let mut k_eff = L::new(s.kappa);
        let mut a_eff = L::new(s.tan_alpha);
        let mut cdx = [0.0; 4];
        let mut cap_x = c(SLIP_STATE_LIMIT);
        let mut cap_y = c(SLIP_STATE_LIMIT);
        if L::any(avx.lt(c(DEFLECTION_LIMIT_SPEED))) {
            // Near standstill (rare at speed): wheel by wheel.
            let (avx_a, vxw_a, vyw_a, re_a) = (
                avx.to_array(),
                vxw.to_array(),
                vyw.to_array(),
                re.to_array(),
            );
            let (kx_a, ky_a, dx_a, dy_a) = (
                co.kx.to_array(),
                co.ky.to_array(),
                co.dx.to_array(),
                co.dy.to_array(),
            );
            let (mut ke, mut ae) = (k_eff.to_array(), a_eff.to_array());
            let (mut cx_a, mut cy_a) = (cap_x.to_array(), cap_y.to_array());
            for i in 0..4 {
                let (avx, vxw, vyw) = (avx_a[i], vxw_a[i], vyw_a[i]);
                if avx < LOW_SPEED {
                    // Low-speed damping on the carcass deflection rate, faded out by LOW_SPEED.
                    let q = avx / LOW_SPEED;
                    let w = (1.0 - q * q) * (1.0 - q * q);
                    let (kx, ky) = (kx_a[i].max(1.0), ky_a[i].max(1.0));
                    cdx[i] = w * k.cdx / kx;
                    ke[i] += cdx[i] * (s.omega[i] * re_a[i] - vxw - avx * s.kappa[i]);
                    ae[i] += w * k.cdy / ky * (-vyw - avx * s.tan_alpha[i]);
                }
                if avx < DEFLECTION_LIMIT_SPEED {
                    let q = avx / DEFLECTION_LIMIT_SPEED;
                    let blend = q * q * (3.0 - 2.0 * q);
                    let lx = mu * dx_a[i] / kx_a[i].max(1.0);
                    let ly = mu * dy_a[i] / ky_a[i].max(1.0);
                    cx_a[i] = lx + (SLIP_STATE_LIMIT - lx) * blend;
                    cy_a[i] = ly + (SLIP_STATE_LIMIT - ly) * blend;
                }
            }
            (k_eff, a_eff) = (L::new(ke), L::new(ae));
            (cap_x, cap_y) = (L::new(cx_a), L::new(cy_a));
        }
        let (fx, fy) = self.tire.forces_lanes(&co, k_eff, a_eff, mu, self.inv_mu);
        // Lift-off guard: no load, no force.
        let fxw = L::select(on, fx, zero);
        let fyw = L::select(on, fy, zero);
        let fxv = fxw * cos_d - fyw * sin_d;
        let fyv = fxw * sin_d + fyw * cos_d;
        let mut hdamp = [0.0; 4];
        if cdx.iter().any(|&c| c > 0.0) {
            let (kx_a, ke, fxw_a, re_a) = (
                co.kx.to_array(),
                k_eff.to_array(),
                fxw.to_array(),
                re.to_array(),
            );
            for i in 0..4 {
                if cdx[i] > 0.0 {
                    // Linearised implicit damping in the wheel-spin equation: d(Fx)/d(omega) r.
                    let kx = kx_a[i].max(1.0);
                    let secant = if ke[i].abs() > 1e-6 {
                        (fxw_a[i] / (ke[i] * kx)).clamp(0.0, 1.0)
                    } else {
                        1.0
                    };
                    hdamp[i] = dt * cdx[i] * kx * re_a[i] * re_a[i] * secant;
                }
            }
        }

        // --- Body accelerations -----------------------------------------------------------
        let drag = k.aero * u * u.abs();
        let sum_fxv = sum(fxv);
        let sum_fyv = sum(fyv);
        let mz = sum(xw * fyv - yw * fxv);
        let fv_tire = fs + L::new(k.jr) * fyv + L::new(k.jp) * fxv;
        let sum_fv = sum(fv_tire);
        let hs = k.hs0 + s.z;
        let cp = k.cp0 + hs * k.mu_tot;
        let cr = k.cr0 + hs * k.mu_tot;
        let pitch_rhs = -sum(lx * fv_tire) + (k.ex * sth * sum_fv - hs * sum_fxv);
        let roll_rhs = sum(yw * fv_tire) + (k.ey * sphi * sum_fv + hs * sum_fyv);
        // Longitudinal-pitch: [M, ms ex cth; -cp, Iy] [ax, thdd] = [b1, pitch_rhs].
        let b1 = sum_fxv - drag + k.ms * k.ex * s.pitch_rate * s.pitch_rate * sth;
        let a12 = k.ms * k.ex * cth;
        let det_x = k.m * k.iys + a12 * cp;
        let ax = (b1 * k.iys - a12 * pitch_rhs) / det_x;
        let thdd = (k.m * pitch_rhs + cp * b1) / det_x;
        // Lateral-roll: [M, -ms ey cphi; cr, Ix] [ay, phdd] = [b3, roll_rhs].
        let b3 = sum_fyv - k.ms * k.ey * s.roll_rate * s.roll_rate * sphi;
        let a12y = -k.ms * k.ey * cphi;
        let det_y = k.m * k.ixs - a12y * cr;
        let ay = (b3 * k.ixs - a12y * roll_rhs) / det_y;
        let phdd = (k.m * roll_rhs - cr * b3) / det_y;
        let rdot = mz * k.inv_iz;
        let mu_c = L::new(k.mu_c);
        let fv = fv_tire - mu_c * (L::new(k.jr) * c(ay) + L::new(k.jp) * c(ax));
        let zdd = sum(fv) * k.inv_ms - k.g;
        // The unsprung masses' inertia couples: lateral through the roll-centre links,
        // longitudinal through the axles (front up, rear down under braking).
        let couple = L::new(k.lat_couple) * c(ay) + L::new(k.lon_couple) * c(ax);
        let zudd = (fz - fv + couple) * L::new(k.inv_mu_c) - c(k.g);

        // --- Engine torque, clutch, wheels ------------------------------------------------
        let it = total_ratio(&self.params.driveline, inp.gear);
        let cap = inp.clutch.clamp(0.0, 1.0) * k.clutch_cap;
        let te = self
            .engine
            .torque_near(s.engine_speed, inp.throttle, &mut self.engine_hint);

        if let Some(o) = out {
            // atan2(y, x) = atan(y / x) for x > 0 (these denominators are >= 1).
            let den = avx.max(c(SLIP_SPEED_FLOOR));
            let slip = (vxw - re * omega) / den;
            let alpha = fastmath::atan(-vyw / den);
            let fxv_acc = ax + k.acc_hx * (thdd * cth - s.pitch_rate * s.pitch_rate * sth);
            let fyv_acc = ay - k.acc_hy * (phdd * cphi - s.roll_rate * s.roll_rate * sphi);
            let fzv_acc = zdd + k.xs * thdd + k.g;
            let tmp = sth * fxv_acc + cth * fzv_acc;
            *o = Outputs {
                t: s.t,
                x: s.x,
                y: s.y,
                z: s.z,
                distance: s.distance,
                psi: s.psi,
                yaw_rate: r,
                roll: s.roll,
                pitch: s.pitch,
                roll_rate: s.roll_rate,
                pitch_rate: s.pitch_rate,
                vx: u,
                vy: v,
                speed,
                ax: cth * fxv_acc - sth * fzv_acc,
                ay: cphi * fyv_acc + sphi * tmp,
                az: -sphi * fyv_acc + cphi * tmp,
                ax_road: ax,
                ay_road: ay,
                beta: fastmath::atan(v / u.max(SLIP_SPEED_FLOOR)),
                delta_sw: inp.steering_wheel,
                delta,
                throttle: inp.throttle,
                brake: inp.brake,
                gear: inp.gear as f64,
                engine_speed: s.engine_speed,
                engine_torque: te,
                fx: fxw.to_array(),
                fy: fyw.to_array(),
                fz: fz.to_array(),
                slip: slip.to_array(),
                alpha: alpha.to_array(),
                omega: s.omega,
                r_eff: re.to_array(),
            };
        }

        s.brake_level += k.brake_gain * (inp.brake.clamp(0.0, 1.0) - s.brake_level);
        let fr = k.rr0 + k.rr2 * speed * speed;
        let tf = (c(s.brake_level) * L::new(k.brake_max) + c(fr) * fz * re).to_array();
        let torque = (-re * fxw).to_array();
        let (re_a, fxw_a) = (re.to_array(), fxw.to_array());
        // Front wheels: free.
        for i in 0..2 {
            s.omega[i] = wheel_update(s.omega[i], torque[i], tf[i], k.iw[i] + hdamp[i], dt);
        }
        let engaged = it > 0.0 && cap > 0.0;
        if s.clutch_locked {
            let wc = 0.5 * (s.omega[2] + s.omega[3]);
            let stall = it * wc < 0.5 * self.engine.idle_speed();
            if !engaged || te.abs() > cap || stall {
                s.clutch_locked = false;
            }
        }
        if s.clutch_locked {
            // Engine, open differential and both rear wheels move together.
            let j4 = 0.25 * self.engine.inertia * it * it;
            let td = 0.5 * k.final_eff * it * te;
            let (w2, w3) = (s.omega[2], s.omega[3]);
            let t2 = td - re_a[2] * fxw_a[2] - tf[2] * w2.signum();
            let t3 = td - re_a[3] * fxw_a[3] - tf[3] * w3.signum();
            let a = k.iw[2] + hdamp[2] + j4;
            let d = k.iw[3] + hdamp[3] + j4;
            let det = a * d - j4 * j4;
            let mut n2 = w2 + dt * (d * t2 - j4 * t3) / det;
            let mut n3 = w3 + dt * (a * t3 - j4 * t2) / det;
            if n2 * w2 < 0.0 {
                n2 = 0.0;
            }
            if n3 * w3 < 0.0 {
                n3 = 0.0;
            }
            s.omega[2] = n2;
            s.omega[3] = n3;
            s.engine_speed = it * 0.5 * (n2 + n3);
        } else {
            let slip_old = s.engine_speed - it * 0.5 * (s.omega[2] + s.omega[3]);
            let tc = if !engaged {
                0.0
            } else if slip_old.abs() > 0.1 {
                cap * slip_old.signum()
            } else {
                te.clamp(-cap, cap)
            };
            let tw = 0.5 * k.final_eff * it * tc;
            for i in 2..4 {
                s.omega[i] = wheel_update(
                    s.omega[i],
                    tw - re_a[i] * fxw_a[i],
                    tf[i],
                    k.iw[i] + hdamp[i],
                    dt,
                );
            }
            s.engine_speed = (s.engine_speed + dt * (te - tc) / self.engine.inertia).max(0.0);
            if engaged {
                let wc = it * 0.5 * (s.omega[2] + s.omega[3]);
                let slip_new = s.engine_speed - wc;
                let synced = slip_new * slip_old <= 0.0 || slip_new.abs() < 0.1;
                if synced && wc >= 0.5 * self.engine.idle_speed() {
                    s.engine_speed = wc;
                    s.clutch_locked = cap >= te.abs();
                }
            }
        }

        // --- Integrate the body (semi-implicit Euler) --------------------------------------
        s.vx = u + dt * (ax + v * r);
        s.vy = v + dt * (ay - u * r);
        s.yaw_rate = r + dt * rdot;
        s.pitch_rate += dt * thdd;
        s.roll_rate += dt * phdd;
        s.vz += dt * zdd;
        let vzu = vzu + c(dt) * zudd;
        s.vzu = vzu.to_array();
        s.zu = (zu + c(dt) * vzu).to_array();
        s.pitch += dt * s.pitch_rate;
        s.roll += dt * s.roll_rate;
        s.z += dt * s.vz;
        s.psi += dt * s.yaw_rate;
        s.x += dt * (s.vx * cpsi - s.vy * spsi);
        s.y += dt * (s.vx * spsi + s.vy * cpsi);
        s.distance += dt * (s.vx * s.vx + s.vy * s.vy).sqrt();
        self.steps += 1;
        // (As i64: a signed conversion is one instruction; the same value below 2^63 steps.)
        s.t = self.steps as i64 as f64 / 1000.0;

        // --- Tire relaxation with the new velocities and wheel speeds -----------------------
        let (u, v, r) = (s.vx, s.vy, s.yaw_rate);
        let vxc = c(u) - c(r) * yw;
        let vyc = c(v) + c(r) * xw;
        let vxw = vxc * cos_d + vyc * sin_d;
        let vyw = -vxc * sin_d + vyc * cos_d;
        let avx = vxw.abs();
        let (dsx, dsy) = (c(k.dt_sigma_x), c(k.dt_sigma_y));
        let one = c(1.0);
        let kn = (L::new(s.kappa) + dsx * (L::new(s.omega) * re - vxw)) / (one + dsx * avx);
        let an = (L::new(s.tan_alpha) - dsy * vyw) / (one + dsy * avx);
        s.kappa = kn.max(-cap_x).min(cap_x).to_array();
        s.tan_alpha = an.max(-cap_y).min(cap_y).to_array();
    }
}

/// The sum of four lanes, in wheel order.
#[inline(always)]
fn sum<L: Lanes>(x: L) -> f64 {
    let [a, b, c, d] = x.to_array();
    ((a + b) + c) + d
}

/// Road-wheel angles FL, FR, RL, RR: the front steer angles plus toe and roll steer.
#[inline]
fn wheel_angles(k: &Consts, dl: f64, dr: f64, susp_roll: [f64; 2]) -> [f64; 4] {
    [
        dl + k.toe[0] + k.roll_steer[0] * susp_roll[0],
        dr + k.toe[1] + k.roll_steer[1] * susp_roll[0],
        k.toe[2] + k.roll_steer[2] * susp_roll[1],
        k.toe[3] + k.roll_steer[3] * susp_roll[1],
    ]
}

/// Suspension roll of each axle: the left-right difference of the suspension extensions over
/// the track (body roll relative to the wheels, without the tire deflections).
fn suspension_roll(k: &Consts, s: &State) -> [f64; 2] {
    let ext = |i: usize| s.z + k.yw[i] * s.roll.sin() - (k.xw[i] - k.xs) * s.pitch.sin() - s.zu[i];
    [
        (ext(0) - ext(1)) / k.track[0],
        (ext(2) - ext(3)) / k.track[1],
    ]
}

/// One wheel's spin update under a smooth torque `torque` and a Coulomb friction torque of
/// magnitude `friction` (brake and rolling resistance), with effective inertia `inertia`:
/// the wheel sticks at zero when friction can stop it within the step.
#[inline]
fn wheel_update(omega: f64, torque: f64, friction: f64, inertia: f64, dt: f64) -> f64 {
    let step = dt / inertia;
    let free = omega + step * torque;
    let stop = step * friction;
    if free.abs() <= stop {
        0.0
    } else {
        free - stop * free.signum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car() -> Vehicle {
        Vehicle::new(&VehicleParams::e30_325i(), 1.0).unwrap()
    }

    #[test]
    fn hot_path_rolling_radius_matches_the_parameter_formula() {
        let p = VehicleParams::e30_325i();
        let c = car();
        for k in 0..=400 {
            let defl = k as f64 * 1e-4 - 0.002;
            let exact = p.tire.rolling_radius.radius(c.k.r0, defl, c.k.defl_ref);
            assert!((c.k.rolling_radius(defl) - exact).abs() < 1e-13, "{defl}");
        }
    }

    #[test]
    fn static_equilibrium_has_zero_accelerations() {
        let mut v = car();
        let mut o = Outputs::default();
        v.step(&Inputs::default(), Some(&mut o));
        assert!(
            o.ax_road.abs() < 1e-9 && o.ay_road.abs() < 1e-9,
            "{} {}",
            o.ax_road,
            o.ay_road
        );
        assert!((o.az - 9.81).abs() < 1e-9, "az {}", o.az);
        let st = v.params().static_wheel_loads();
        for (i, (fz, expect)) in o.fz.iter().zip(st).enumerate() {
            assert!((fz - expect).abs() < 1e-6, "wheel {i}: {fz} vs {expect}");
        }
        let s = v.state();
        assert!(s.vz.abs() < 1e-12 && s.pitch_rate.abs() < 1e-12 && s.roll_rate.abs() < 1e-12);
        assert!(s.vzu.iter().all(|w| w.abs() < 1e-12));
    }

    #[test]
    fn ackermann_turns_the_inner_wheel_more() {
        let v = car();
        let a = v.wheel_angles(5.0);
        assert!(a[0] > a[1] && a[1] > 0.0, "{a:?}");
        let b = v.wheel_angles(-5.0);
        assert!(
            (a[0] + b[1]).abs() < 1e-12 && (a[1] + b[0]).abs() < 1e-12,
            "mirror symmetry"
        );
        // Full lock clamps the mean angle.
        let c = v.wheel_angles(100.0);
        assert!(0.5 * (c[0] + c[1]) <= 0.62 && c.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn wheel_update_sticks_and_never_reverses_under_friction() {
        assert_eq!(wheel_update(0.5, 0.0, 1000.0, 1.0, 1e-3), 0.0);
        assert_eq!(wheel_update(0.0, 10.0, 1000.0, 1.0, 1e-3), 0.0);
        let w = wheel_update(10.0, 0.0, 100.0, 1.0, 1e-3);
        assert!((w - 9.9).abs() < 1e-12);
        let w = wheel_update(-10.0, 0.0, 100.0, 1.0, 1e-3);
        assert!((w + 9.9).abs() < 1e-12);
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_copy_of_the_step_is_bit_identical_to_the_portable_one() {
        if crate::simd::Avx2Fma::detect().is_none() {
            return;
        }
        let (mut a, mut b) = (car(), car());
        a.set_rolling(25.0, 4);
        b.set_rolling(25.0, 4);
        // Slalom steering with throttle, then hard braking to standstill (low-speed paths).
        for n in 0..9000 {
            let t = n as f64 * DT;
            let inp = Inputs {
                steering_wheel: 2.0 * (3.0 * t).sin(),
                throttle: if t < 3.0 { 0.6 } else { 0.0 },
                brake: if t > 4.0 { 0.9 } else { 0.0 },
                gear: 4,
                clutch: if t > 4.0 { 0.0 } else { 1.0 },
            };
            let (mut oa, mut ob) = (Outputs::default(), Outputs::default());
            a.step_portable(&inp, Some(&mut oa));
            // SAFETY: AVX2 is supported (checked above).
            unsafe { b.step_avx2(&inp, Some(&mut ob)) };
            assert_eq!(
                format!("{:?}", a.state()),
                format!("{:?}", b.state()),
                "step {n}"
            );
            assert_eq!(format!("{oa:?}"), format!("{ob:?}"), "step {n}");
        }
        assert!(a.state().vx.abs() < 0.05, "stopped: {}", a.state().vx);
    }

    #[test]
    fn invalid_friction_is_an_error() {
        assert!(Vehicle::new(&VehicleParams::e30_325i(), f64::NAN).is_err());
        assert!(Vehicle::new(&VehicleParams::e30_325i(), 0.0).is_err());
    }
}
