//! Maps from received signal-to-noise ratio to the normalised supported rate `R ∈ [0, 1]`.
//!
//! The paper omits this map ("the application of an approximation that relates received
//! signal strength to bit-error-rate and, in turn, supported communication rate is omitted
//! \[14\]"). Two are provided, both functions of the SNR `γ = P_R / N0` (linear, powers in mW;
//! `γ_dB = P_R,dBm − N0,dBm`):
//!
//! - [`RateModel::Erf`], Fink's thesis model, also used by his group's public code:
//!   `R = erf(√γ)`.
//! - [`RateModel::Oqpsk802154`], the IEEE 802.15.4 2.4 GHz O-QPSK PHY (the Zigbee radios
//!   of the paper's experiment). The standard's bit error rate (IEEE 802.15.4-2006,
//!   Annex E) is
//!   `BER = (8/15)(1/16) Σ_{k=2}^{16} (−1)^k C(16, k) exp(20 γ (1/k − 1))`,
//!   a packet of `L` bytes is lost when any of its `8L` bits is wrong,
//!   `PER = 1 − (1 − BER)^{8L}`, and the rate is the delivery ratio `R = 1 − PER`.
//!   Here `N0` should be the receiver's effective noise floor (about −95 to −100 dBm for
//!   such radios), not the default −70 dBm that suits the erf map.
//!
//! Other maps implement [`RateMap`] and go to [`super::RadioModel::with_rate_map`].

use serde::{Deserialize, Serialize};

use crate::stats::erf;

/// A map from SNR (dB) to the normalised supported rate.
///
/// Contract, which the moment table relies on: `rate` is finite, in `[0, 1]`, smooth, and
/// nondecreasing in `snr_db`, with limits (usually 0 and 1) at `∓∞`.
pub trait RateMap: std::fmt::Debug + Send + Sync {
    /// Supported rate at SNR `snr_db = P_R,dBm − N0,dBm`.
    fn rate(&self, snr_db: f64) -> f64;
}

/// The built-in rate maps, chosen by `radio.rate_model` in a world file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RateModelKind {
    /// `R = erf(√γ)` (Fink's thesis). Default.
    #[default]
    Erf,
    /// IEEE 802.15.4 O-QPSK: `R = (1 − BER(γ))^{8L}` with `L = radio.packet_bytes`.
    Oqpsk802154,
}

/// A built-in rate map with its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RateModel {
    /// `R = erf(√γ)`.
    Erf,
    /// IEEE 802.15.4 O-QPSK delivery ratio for packets of `packet_bytes` bytes.
    Oqpsk802154 {
        /// Packet length `L`, bytes.
        packet_bytes: u32,
    },
}

impl RateMap for RateModel {
    #[inline]
    fn rate(&self, snr_db: f64) -> f64 {
        match *self {
            RateModel::Erf => erf_rate(snr_db),
            RateModel::Oqpsk802154 { packet_bytes } => oqpsk_rate(snr_db, packet_bytes),
        }
    }
}

/// `erf(√γ)` with `√γ = 10^{γ_dB / 20}`.
#[inline]
pub fn erf_rate(snr_db: f64) -> f64 {
    erf(10f64.powf(snr_db / 20.0))
}

/// The IEEE 802.15.4 O-QPSK bit error rate at linear SNR `snr` (Annex E of the 2006
/// standard). Tends to 1/2 as `snr → 0`.
pub fn oqpsk_ber(snr: f64) -> f64 {
    // Σ_{k=2}^{16} (−1)^k C(16, k) e^{20 γ (1/k − 1)}; the terms alternate, and at γ = 0
    // they sum to 15 from magnitudes up to 12870, so about 3 of 16 digits are lost there.
    let mut binom = 16.0; // C(16, 1)
    let mut sum = 0.0;
    for k in 2..=16u32 {
        let kf = f64::from(k);
        binom *= (17.0 - kf) / kf;
        let term = binom * (20.0 * snr * (1.0 / kf - 1.0)).exp();
        sum += if k % 2 == 0 { term } else { -term };
    }
    ((8.0 / 15.0) * (1.0 / 16.0) * sum).clamp(0.0, 0.5)
}

/// `(1 − BER)^{8L}`: the delivery ratio of an `L`-byte packet.
#[inline]
pub fn oqpsk_rate(snr_db: f64, packet_bytes: u32) -> f64 {
    let ber = oqpsk_ber(10f64.powf(snr_db / 10.0));
    (8.0 * f64::from(packet_bytes) * (-ber).ln_1p()).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erf_rate_matches_definition() {
        // γ = 1 (0 dB): erf(1).
        assert!((erf_rate(0.0) - 0.842_700_792_949_714_9).abs() < 1e-15);
        assert!(erf_rate(-200.0) < 1e-9);
        assert_eq!(erf_rate(30.0), 1.0);
    }

    #[test]
    fn oqpsk_ber_limits_and_monotone() {
        assert!((oqpsk_ber(0.0) - 0.5).abs() < 1e-12);
        let mut last = 0.5;
        for k in 1..200 {
            let b = oqpsk_ber(k as f64 * 0.02);
            assert!(
                b <= last + 1e-15,
                "BER not decreasing at γ = {}",
                k as f64 * 0.02
            );
            last = b;
        }
        // High SNR: the k = 2 term dominates, BER ≈ (8/15)(1/16)·120·e^{−10γ}.
        let g: f64 = 3.0;
        let approx = (8.0 / 15.0) / 16.0 * 120.0 * (-10.0 * g).exp();
        assert!((oqpsk_ber(g) / approx - 1.0).abs() < 1e-3);
    }

    #[test]
    fn oqpsk_rate_is_delivery_ratio() {
        let r = oqpsk_rate(0.0, 50);
        let ber = oqpsk_ber(1.0);
        assert!((r - (1.0 - ber).powi(400)).abs() < 1e-12);
        assert!(oqpsk_rate(-30.0, 50) < 1e-100);
        assert!((oqpsk_rate(15.0, 50) - 1.0).abs() < 1e-12);
    }
}
