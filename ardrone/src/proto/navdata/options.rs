//! Navdata option payloads, tags 0..=27, field for field as in the SDK's
//! `navdata_common.h` (names in snake_case). Each struct is the payload after the
//! 4-byte tag/size header; units are the firmware's (see each field).

use crate::proto::wire::wire_struct;

/// A 3×3 matrix, row-major.
pub type M33 = [f32; 9];
/// A 3-vector.
pub type V31 = [f32; 3];

wire_struct! {
    /// Tag 0, the ~15 Hz summary the ground station lives on.
    pub struct Demo {
        /// `major << 16 | minor`; see [`ControlState`](super::ControlState).
        pub ctrl_state: u32,
        /// Battery, in percent.
        pub vbat_flying_percentage: u32,
        /// Pitch, milli-degrees.
        pub theta: f32,
        /// Roll, milli-degrees.
        pub phi: f32,
        /// Yaw, milli-degrees.
        pub psi: f32,
        /// Millimetres.
        pub altitude: i32,
        /// Body-frame velocities, mm/s.
        pub vx: f32,
        pub vy: f32,
        pub vz: f32,
        pub num_frames: u32,
        pub detection_camera_rot: M33,
        pub detection_camera_trans: V31,
        pub detection_tag_index: u32,
        pub detection_camera_type: u32,
        pub drone_camera_rot: M33,
        pub drone_camera_trans: V31,
    }
}

wire_struct! {
    /// Tag 1: bits 31..21 seconds, 20..0 microseconds.
    pub struct Time {
        pub time: u32,
    }
}

impl Time {
    /// Seconds since the drone booted.
    pub fn seconds(&self) -> f64 {
        (self.time >> 21) as f64 + (self.time & 0x1F_FFFF) as f64 * 1e-6
    }
}

wire_struct! {
    /// Tag 2.
    pub struct RawMeasures {
        pub raw_accs: [u16; 3],
        pub raw_gyros: [i16; 3],
        pub raw_gyros_110: [i16; 2],
        /// Millivolts.
        pub vbat_raw: u32,
        pub us_debut_echo: u16,
        pub us_fin_echo: u16,
        pub us_association_echo: u16,
        pub us_distance_echo: u16,
        pub us_courbe_temps: u16,
        pub us_courbe_valeur: u16,
        pub us_courbe_ref: u16,
        pub flag_echo_ini: u16,
        pub nb_echo: u16,
        pub sum_echo: u32,
        pub alt_temp_raw: i32,
        pub gradient: i16,
    }
}

wire_struct! {
    /// Tag 3.
    pub struct PhysMeasures {
        pub accs_temp: f32,
        pub gyro_temp: u16,
        /// Milli-g.
        pub phys_accs: V31,
        pub phys_gyros: V31,
        pub alim3v3: u32,
        pub vref_epson: u32,
        pub vref_idg: u32,
    }
}

wire_struct! {
    /// Tag 4.
    pub struct GyrosOffsets {
        pub offset_g: V31,
    }
}

wire_struct! {
    /// Tag 5.
    pub struct EulerAngles {
        pub theta_a: f32,
        pub phi_a: f32,
    }
}

wire_struct! {
    /// Tag 6.
    pub struct References {
        pub ref_theta: i32,
        pub ref_phi: i32,
        pub ref_theta_i: i32,
        pub ref_phi_i: i32,
        pub ref_pitch: i32,
        pub ref_roll: i32,
        pub ref_yaw: i32,
        pub ref_psi: i32,
        pub vx_ref: f32,
        pub vy_ref: f32,
        pub theta_mod: f32,
        pub phi_mod: f32,
        pub k_v_x: f32,
        pub k_v_y: f32,
        pub k_mode: u32,
        pub ui_time: f32,
        pub ui_theta: f32,
        pub ui_phi: f32,
        pub ui_psi: f32,
        pub ui_psi_accuracy: f32,
        pub ui_seq: i32,
    }
}

wire_struct! {
    /// Tag 7.
    pub struct Trims {
        pub angular_rates_trim_r: f32,
        pub euler_angles_trim_theta: f32,
        pub euler_angles_trim_phi: f32,
    }
}

wire_struct! {
    /// Tag 8.
    pub struct RcReferences {
        pub rc_ref_pitch: i32,
        pub rc_ref_roll: i32,
        pub rc_ref_yaw: i32,
        pub rc_ref_gaz: i32,
        pub rc_ref_ag: i32,
    }
}

wire_struct! {
    /// Tag 9.
    pub struct Pwm {
        pub motor1: u8,
        pub motor2: u8,
        pub motor3: u8,
        pub motor4: u8,
        pub sat_motor1: u8,
        pub sat_motor2: u8,
        pub sat_motor3: u8,
        pub sat_motor4: u8,
        pub gaz_feed_forward: f32,
        pub gaz_altitude: f32,
        pub altitude_integral: f32,
        pub vz_ref: f32,
        pub u_pitch: i32,
        pub u_roll: i32,
        pub u_yaw: i32,
        pub yaw_u_i: f32,
        pub u_pitch_planif: i32,
        pub u_roll_planif: i32,
        pub u_yaw_planif: i32,
        pub u_gaz_planif: f32,
        pub current_motor1: u16,
        pub current_motor2: u16,
        pub current_motor3: u16,
        pub current_motor4: u16,
        pub altitude_prop: f32,
        pub altitude_der: f32,
    }
}

wire_struct! {
    /// Tag 10.
    pub struct Altitude {
        pub altitude_vision: i32,
        pub altitude_vz: f32,
        pub altitude_ref: i32,
        pub altitude_raw: i32,
        pub obs_acc_z: f32,
        pub obs_alt: f32,
        pub obs_x: V31,
        pub obs_state: u32,
        pub est_vb: [f32; 2],
        pub est_state: u32,
    }
}

wire_struct! {
    /// Tag 11.
    pub struct VisionRaw {
        pub vision_tx_raw: f32,
        pub vision_ty_raw: f32,
        pub vision_tz_raw: f32,
    }
}

wire_struct! {
    /// Tag 12.
    pub struct VisionOf {
        pub of_dx: [f32; 5],
        pub of_dy: [f32; 5],
    }
}

wire_struct! {
    /// Tag 13.
    pub struct Vision {
        pub vision_state: u32,
        pub vision_misc: i32,
        pub vision_phi_trim: f32,
        pub vision_phi_ref_prop: f32,
        pub vision_theta_trim: f32,
        pub vision_theta_ref_prop: f32,
        pub new_raw_picture: i32,
        pub theta_capture: f32,
        pub phi_capture: f32,
        pub psi_capture: f32,
        pub altitude_capture: i32,
        /// Seconds in bits 31..21, microseconds in 20..0, as in [`Time`].
        pub time_capture: u32,
        pub body_v: V31,
        pub delta_phi: f32,
        pub delta_theta: f32,
        pub delta_psi: f32,
        pub gold_defined: u32,
        pub gold_reset: u32,
        pub gold_x: f32,
        pub gold_y: f32,
    }
}

wire_struct! {
    /// Tag 14.
    pub struct VisionPerf {
        pub time_szo: f32,
        pub time_corners: f32,
        pub time_compute: f32,
        pub time_tracking: f32,
        pub time_trans: f32,
        pub time_update: f32,
        pub time_custom: [f32; 20],
    }
}

wire_struct! {
    /// Tag 15.
    pub struct TrackersSend {
        pub locked: [i32; 30],
        pub point: [[i32; 2]; 30],
    }
}

wire_struct! {
    /// Tag 16: up to four detected tags; `type` is `source << 16 | tag`.
    pub struct VisionDetect {
        pub nb_detected: u32,
        pub r#type: [u32; 4],
        pub xc: [u32; 4],
        pub yc: [u32; 4],
        pub width: [u32; 4],
        pub height: [u32; 4],
        pub dist: [u32; 4],
        pub orientation_angle: [f32; 4],
        pub rotation: [M33; 4],
        pub translation: [V31; 4],
        pub camera_source: [u32; 4],
    }
}

wire_struct! {
    /// Tag 17.
    pub struct Watchdog {
        pub watchdog: i32,
    }
}

wire_struct! {
    /// Tag 18.
    pub struct AdcDataFrame {
        pub version: u32,
        pub data_frame: [u8; 32],
    }
}

wire_struct! {
    /// Tag 19 (65 bytes with its header, so unaligned).
    pub struct VideoStream {
        pub quant: u8,
        pub frame_size: u32,
        pub frame_number: u32,
        pub atcmd_ref_seq: u32,
        pub atcmd_mean_ref_gap: u32,
        pub atcmd_var_ref_gap: f32,
        pub atcmd_ref_quality: u32,
        pub out_bitrate: u32,
        pub desired_bitrate: u32,
        pub data1: i32,
        pub data2: i32,
        pub data3: i32,
        pub data4: i32,
        pub data5: i32,
        pub tcp_queue_level: u32,
        pub fifo_queue_level: u32,
    }
}

wire_struct! {
    /// Tag 20.
    pub struct Games {
        pub double_tap_counter: u32,
        pub finish_line_counter: u32,
    }
}

wire_struct! {
    /// Tag 21.
    pub struct PressureRaw {
        pub up: i32,
        pub ut: i16,
        pub temperature_meas: i32,
        pub pression_meas: i32,
    }
}

wire_struct! {
    /// Tag 22.
    pub struct Magneto {
        pub mx: i16,
        pub my: i16,
        pub mz: i16,
        /// Milli-gauss.
        pub magneto_raw: V31,
        pub magneto_rectified: V31,
        pub magneto_offset: V31,
        pub heading_unwrapped: f32,
        pub heading_gyro_unwrapped: f32,
        pub heading_fusion_unwrapped: f32,
        pub magneto_calibration_ok: u8,
        pub magneto_state: u32,
        pub magneto_radius: f32,
        pub error_mean: f32,
        pub error_var: f32,
    }
}

wire_struct! {
    /// Tag 23.
    pub struct WindSpeed {
        /// m/s.
        pub wind_speed: f32,
        /// Radians.
        pub wind_angle: f32,
        pub wind_compensation_theta: f32,
        pub wind_compensation_phi: f32,
        pub state_x1: f32,
        pub state_x2: f32,
        pub state_x3: f32,
        pub state_x4: f32,
        pub state_x5: f32,
        pub state_x6: f32,
        pub magneto_debug1: f32,
        pub magneto_debug2: f32,
        pub magneto_debug3: f32,
    }
}

wire_struct! {
    /// Tag 24. The booleans are 32-bit `bool_t`.
    pub struct KalmanPressure {
        pub offset_pressure: f32,
        pub est_z: f32,
        pub est_zdot: f32,
        pub est_bias_pwm: f32,
        pub est_biais_pression: f32,
        pub offset_us: f32,
        pub prediction_us: f32,
        pub cov_alt: f32,
        pub cov_pwm: f32,
        pub cov_vitesse: f32,
        pub bool_effet_sol: i32,
        pub somme_inno: f32,
        pub flag_rejet_us: i32,
        pub u_multisinus: f32,
        pub gaz_altitude: f32,
        pub flag_multisinus: i32,
        pub flag_multisinus_debut: i32,
    }
}

wire_struct! {
    /// Tag 25. `hdvideo_state` bits: 0 FIFO_FULL, 8 USB_PRESENT, 9 RECORDING, 10 USB_FULL.
    pub struct HdvideoStream {
        pub hdvideo_state: u32,
        pub storage_fifo_nb_packets: u32,
        pub storage_fifo_size: u32,
        /// KiB.
        pub usbkey_size: u32,
        pub usbkey_freespace: u32,
        pub frame_number: u32,
        /// Seconds.
        pub usbkey_remaining_time: u32,
    }
}

wire_struct! {
    /// Tag 26.
    pub struct Wifi {
        pub link_quality: u32,
    }
}

wire_struct! {
    /// Tag 27 as firmware before 2.4 sends it (12 bytes).
    pub struct Zimmu3000 {
        pub vzimmu_lsb: i32,
        pub vzfind: f32,
    }
}

wire_struct! {
    /// One GPS receiver channel.
    pub struct SatChannel {
        pub sat: u8,
        pub cn0: u8,
    }
}

wire_struct! {
    /// Tag 27 as firmware 2.4.x sends it (216 bytes): the flight recorder's GPS.
    pub struct Gps {
        pub latitude: f64,
        pub longitude: f64,
        pub elevation: f64,
        pub hdop: f64,
        pub data_available: i32,
        pub zero_validated: i32,
        pub wpt_validated: i32,
        pub lat0: f64,
        pub lon0: f64,
        pub lat_fuse: f64,
        pub lon_fuse: f64,
        pub gps_state: u32,
        pub x_traj: f32,
        pub x_ref: f32,
        pub y_traj: f32,
        pub y_ref: f32,
        pub theta_p: f32,
        pub phi_p: f32,
        pub theta_i: f32,
        pub phi_i: f32,
        pub theta_d: f32,
        pub phi_d: f32,
        pub vdop: f64,
        pub pdop: f64,
        pub speed: f32,
        pub last_frame_timestamp: u32,
        pub degree: f32,
        pub degree_mag: f32,
        pub ehpe: f32,
        pub ehve: f32,
        pub c_n0: f32,
        pub nb_satellites: u32,
        pub channels: [SatChannel; 12],
        pub gps_plugged: i32,
        pub ephemeris_status: u32,
        pub vx_traj: f32,
        pub vy_traj: f32,
        pub firmware_status: u32,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::proto::wire::Wire;

    /// On-wire sizes from the protocol doc, header included.
    #[test]
    fn payload_sizes_match_the_sdk() {
        let sizes = [
            (Demo::SIZE, 148),
            (Time::SIZE, 8),
            (RawMeasures::SIZE, 52),
            (PhysMeasures::SIZE, 46),
            (GyrosOffsets::SIZE, 16),
            (EulerAngles::SIZE, 12),
            (References::SIZE, 88),
            (Trims::SIZE, 16),
            (RcReferences::SIZE, 24),
            (Pwm::SIZE, 76),
            (Altitude::SIZE, 56),
            (VisionRaw::SIZE, 16),
            (VisionOf::SIZE, 44),
            (Vision::SIZE, 92),
            (VisionPerf::SIZE, 108),
            (TrackersSend::SIZE, 364),
            (VisionDetect::SIZE, 328),
            (Watchdog::SIZE, 8),
            (AdcDataFrame::SIZE, 40),
            (VideoStream::SIZE, 65),
            (Games::SIZE, 12),
            (PressureRaw::SIZE, 18),
            (Magneto::SIZE, 75),
            (WindSpeed::SIZE, 56),
            (KalmanPressure::SIZE, 72),
            (HdvideoStream::SIZE, 32),
            (Wifi::SIZE, 8),
            (Zimmu3000::SIZE, 12),
            (Gps::SIZE, 216),
        ];
        for (i, (payload, wire)) in sizes.into_iter().enumerate() {
            assert_eq!(payload + 4, wire, "entry {i}");
        }
    }
}
