"""Sensor models: encoders, torque flanges, housing accelerometer, case thermometer. Seeded: the same seed gives the
same samples, bit for bit. Each sensor samples on its own clock (sample k at k / rate) and keeps its filter state
across blocks."""

from __future__ import annotations

import math

import numpy as np
import scipy.signal
from numba import njit

from rv_msgs_py.units import STANDARD_GRAVITY_M_S2
from rv_sim_node.rig.config import (ANTI_ALIAS_MAX_FRACTION, AccelerometerConfig, EncoderConfig, ThermometerConfig,
                                    TorqueSensorConfig)


class Clock:
    """Sample instants k / rate, k = 1, 2, ...: which of them fall in (t_a, t_b]."""

    def __init__(self, rate_hz: float):
        self.rate = float(rate_hz)
        self.next_k = 0

    def take(self, t_end: float) -> tuple[int, np.ndarray]:
        """(k0, the instants in (the last t_end, t_end]) (k0: the first one's k; its next where there are none)."""
        k_end = math.floor(t_end * self.rate + 1e-9)
        k0 = self.next_k
        if k_end < k0:  # none (a slow sensor's usual case in a control period)
            return k0, _NO_INSTANTS
        self.next_k = k_end + 1
        return k0, np.arange(k0, self.next_k) / self.rate


_NO_INSTANTS = np.empty(0)  # shared: an empty array holds nothing to change (left writeable: numba types a read-only
# array apart, and would compile the sensors' readings again for it)


class Encoder:
    """Absolute multi-turn encoder: graduation/eccentricity error harmonics, then quantization to 2^bits per rev."""

    def __init__(self, cfg: EncoderConfig):
        self.cfg = cfg
        self.res = 2.0 * math.pi / 2 ** cfg.bits
        self._harmonics = np.array(cfg.error_harmonics, dtype=float).reshape(-1, 3)  # order, amplitude_rad, phase

    def measure(self, angle_rad: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Readings (rad) of the shaft angles angle_rad (1-D), into out (1-D, e.g. a block's column) if given."""
        x = np.asarray(angle_rad, dtype=float)
        y = np.empty_like(x) if out is None else out
        _encoder_reading(x, self._harmonics, self.res, y)
        return y


@njit(cache=True, _nrt=False)
def _encoder_reading(angle_rad, harmonics, res_rad, y):
    """Encoder readings into y: angle + sum of amplitude * sin(order * angle + phase), rounded to a multiple of
    res_rad (halves up). A compiled loop: the rig reads its encoders every control period (a few samples), where a
    numpy call per harmonic and per operation would cost more than the samples."""
    for k in range(angle_rad.shape[0]):
        x = angle_rad[k]
        e = x
        for j in range(harmonics.shape[0]):
            e += harmonics[j, 1] * np.sin(harmonics[j, 0] * x + harmonics[j, 2])
        y[k] = np.floor(e / res_rad + 0.5) * res_rad


@njit(cache=True)
def sosfilt_state(sos, x, zi):
    """scipy.signal.sosfilt along axis 0 with state zi[section, channel, 2] (updated in place), compiled: the sensors
    filter a few samples per control period, where scipy's per-call overhead (~100 us) would dominate (their
    compiled readings run its loop, _sosfilt_into, inside theirs). Designs still come from scipy.signal; equality with
    scipy.signal.sosfilt is tested."""
    y = np.empty_like(x)
    _sosfilt_into(sos, x, zi, y)
    return y


@njit(cache=True, _nrt=False)
def _sosfilt_into(sos, x, zi, y):
    """sosfilt_state into y, without reference counting (see dynamics.kernel)."""
    n, ch = x.shape
    for c in range(ch):
        for k in range(n):
            v = x[k, c]
            for s_ in range(sos.shape[0]):
                # scipy's second-order sections are normalized: a0 = sos[s_, 3] = 1
                b0, b1, b2, a1, a2 = sos[s_, 0], sos[s_, 1], sos[s_, 2], sos[s_, 4], sos[s_, 5]
                out = b0 * v + zi[s_, c, 0]
                zi[s_, c, 0] = b1 * v - a1 * out + zi[s_, c, 1]
                zi[s_, c, 1] = b2 * v - a2 * out
                v = out
            y[k, c] = v


class _Filtered:
    """A stateful SOS filter's sections and state, for the compiled readings."""

    def __init__(self, sos: np.ndarray, channels: int):
        self.sos = sos
        self.zi = np.zeros((self.sos.shape[0], channels, 2))
        self.primed = False

    def prime(self, x: np.ndarray) -> None:
        """Before the first samples x: start from the steady state of the first one (a sensor that was on before
        the run). Later calls, and a call with no samples, leave the state alone: each measure() makes it."""
        if not self.primed and len(x):
            zi1 = scipy.signal.sosfilt_zi(self.sos)
            self.zi = np.ascontiguousarray(zi1[:, None, :] * x[0][None, :, None])
            self.primed = True


def _lowpass(order: int, cutoff_hz: float, rate_hz: float) -> np.ndarray:
    """A Butterworth low-pass at cutoff_hz for samples at rate_hz; the config's rules keep the cutoff below 0.45
    rate_hz (rv_sim_node.rig.config.sensor_rate_problems)."""
    if cutoff_hz >= ANTI_ALIAS_MAX_FRACTION * rate_hz:
        raise ValueError(f"a low-pass at {cutoff_hz:g} Hz cannot stop aliasing at {rate_hz:g} samples/s")
    return scipy.signal.butter(order, cutoff_hz, fs=rate_hz, output="sos")


class TorqueSensor:
    """Torque flange: 2nd-order Butterworth low-pass at its bandwidth, offset, white noise, range clipping."""

    def __init__(self, cfg: TorqueSensorConfig, rng: np.random.Generator):
        self.cfg = cfg
        self.rng = rng
        self.filt = _Filtered(_lowpass(2, cfg.bandwidth_hz, cfg.rate_hz), 1)

    def measure(self, torque_nm: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Readings (N.m) of the torques torque_nm (1-D), into out (1-D, e.g. a block's column) if given."""
        x = np.asarray(torque_nm, dtype=float)
        self.filt.prime(x[:, None])
        noise = self.rng.normal(0.0, self.cfg.noise_rms_nm, len(x))
        y = np.empty_like(x) if out is None else out
        _torque_reading(x[:, None], self.filt.sos, self.filt.zi, self.cfg.offset_nm, noise, self.cfg.range_nm,
                        y[:, None])
        return y


@njit(cache=True, _nrt=False)
def _within(x, limit):
    """x clipped to +-limit, as np.minimum(np.maximum(x, -limit), limit) does it (a NaN stays NaN)."""
    if x < -limit:
        return -limit
    if x > limit:
        return limit
    return x


@njit(cache=True, _nrt=False)
def _torque_reading(torque_nm, sos, zi, offset_nm, noise_nm, range_nm, y):
    """Torque flange readings into y (samples x 1): the low-pass (state zi[section, 0, 2], updated), + offset +
    noise, clipped to +-range_nm (a NaN stays NaN). One compiled pass (see _encoder_reading)."""
    _sosfilt_into(sos, torque_nm, zi, y)
    for k in range(y.shape[0]):
        y[k, 0] = _within(y[k, 0] + offset_nm + noise_nm[k], range_nm)


class Thermometer:
    """Case thermometer: white noise, then rounded to its resolution (rig.config.ThermometerConfig)."""

    def __init__(self, cfg: ThermometerConfig, rng: np.random.Generator):
        self.cfg = cfg
        self.rng = rng

    def measure(self, temperature_k: np.ndarray) -> np.ndarray:
        """Readings (K) of the case temperatures temperature_k (1-D)."""
        y = np.asarray(temperature_k, dtype=float) + self.rng.normal(0.0, self.cfg.noise_rms_kelvin, len(temperature_k))
        res = self.cfg.resolution_kelvin
        return np.round(y / res) * res if res > 0.0 else y


class Accelerometer:
    """Three-axis accelerometer on a DAQ: mounted resonance (2nd order, if below Nyquist), anti-alias low-pass at its
    bandwidth, saturation at its range, volts at the true sensitivity plus white noise from the noise density over
    the Nyquist band, the DAQ's clipping at +-daq_range_v and quantization to daq_bits, back to m/s^2 with the
    nominal sensitivity (so a sensitivity error scales every reading, as an uncalibrated channel would)."""

    def __init__(self, cfg: AccelerometerConfig, rng: np.random.Generator):
        self.cfg = cfg
        self.rng = rng
        sos = _lowpass(4, cfg.bandwidth_hz, cfg.rate_hz)
        if cfg.mounted_resonance_hz < ANTI_ALIAS_MAX_FRACTION * cfg.rate_hz:
            w = 2.0 * math.pi * cfg.mounted_resonance_hz
            b, a = scipy.signal.bilinear([w * w], [1.0, w / cfg.resonance_q, w * w], fs=cfg.rate_hz)
            sos = np.vstack([scipy.signal.tf2sos(b, a), sos])
        self.filt = _Filtered(sos, 3)
        self.range_m_s2 = cfg.range_g * STANDARD_GRAVITY_M_S2
        nominal_v_per_m_s2 = cfg.sensitivity_mv_per_g * 1e-3 / STANDARD_GRAVITY_M_S2
        self.true_v_per_m_s2 = nominal_v_per_m_s2 * (1.0 + cfg.sensitivity_error_percent / 100.0)
        self.nominal_m_s2_per_v = 1.0 / nominal_v_per_m_s2
        self.noise_v = (cfg.noise_density_g_per_sqrt_hz * math.sqrt(cfg.rate_hz / 2.0) * STANDARD_GRAVITY_M_S2
                        * self.true_v_per_m_s2)
        self.lsb_v = 2.0 * cfg.daq_range_v / 2 ** cfg.daq_bits

    def measure(self, accel_m_s2: np.ndarray) -> np.ndarray:
        x = np.ascontiguousarray(accel_m_s2, dtype=float)
        self.filt.prime(x)
        noise = self.rng.normal(0.0, self.noise_v, x.shape)
        y = np.empty_like(x)
        _accelerometer_reading(x, self.filt.sos, self.filt.zi, self.range_m_s2, self.true_v_per_m_s2, noise,
                               self.cfg.daq_range_v, self.lsb_v, self.nominal_m_s2_per_v, y)
        return y


@njit(cache=True, _nrt=False)
def _accelerometer_reading(accel_m_s2, sos, zi, range_m_s2, true_v_per_m_s2, noise_v, daq_range_v, lsb_v,
                           nominal_m_s2_per_v, y):
    """Accelerometer readings into y (samples x axes): the filters (state zi, updated), the sensor's range, volts
    plus noise, the DAQ's range, its quantization (halves to even, as numpy rounds), back to m/s^2 at the nominal
    sensitivity. A NaN stays NaN. One compiled pass (see _encoder_reading)."""
    _sosfilt_into(sos, accel_m_s2, zi, y)
    for k in range(y.shape[0]):
        for c in range(y.shape[1]):
            u = _within(_within(y[k, c], range_m_s2) * true_v_per_m_s2 + noise_v[k, c], daq_range_v)
            y[k, c] = np.rint(u / lsb_v) * lsb_v * nominal_m_s2_per_v


@njit(cache=True, _nrt=False)
def _state(prev, rows, k, d):
    return prev[d] if k == 0 else rows[k - 1, d]


@njit(cache=True, _nrt=False)
def _interval(tt, i, t):
    """The step interval [tt[i], tt[i + 1]] holding t, searched on from interval i (the sample times ascend)."""
    while i < tt.shape[0] - 2 and tt[i + 1] < t:
        i += 1
    return i


@njit(cache=True, _nrt=False)
def _coupling_torque(q_prev, v_prev, q, v, k, di, dj, coef):
    """A spring's torque k (a q_i + b q_j) + c (a v_i + b v_j) at step end k (coef = (a, b, k, c))."""
    return coef[2] * (coef[0] * _state(q_prev, q, k, di) + coef[1] * _state(q_prev, q, k, dj)) + \
        coef[3] * (coef[0] * _state(v_prev, v, k, di) + coef[1] * _state(v_prev, v, k, dj))


@njit(cache=True)
def true_signals(tt, q_prev, v_prev, a_prev, q, v, a, ts_enc, ts_tq, ts_acc, enc_dofs, spr_dofs, spr_coef,
                 acc_dofs, acc_coef):
    """The true (noise-free) sensor signals at the sample instants of one block interval, from the step-end states
    (state 0 = the previous interval's last step, then the rows of q, v, a at times tt[1:]; ts_* ascending):
    - shaft angles (rad) of enc_dofs at ts_enc: cubic Hermite between step ends (angles and speeds);
    - coupling torques (N.m) at ts_tq: k (a q_i + b q_j) + c (a v_i + b v_j) per spring (spr_dofs[s] = (i, j),
      spr_coef[s] = (a, b, k, c)), linear between step ends;
    - housing point acceleration (m/s^2; x radial, y tangential, z = 0) at ts_acc: sum over acc_dofs of
      acc_coef[d] * a_d, linear between step ends.
    One compiled pass instead of ~40 small numpy calls per block (their overhead dominated the rig's sensors)."""
    enc = np.empty((ts_enc.shape[0], enc_dofs.shape[0]))
    tq = np.empty((ts_tq.shape[0], spr_dofs.shape[0]))
    acc = np.zeros((ts_acc.shape[0], 3))
    _true_signals_into(tt, q_prev, v_prev, a_prev, q, v, a, ts_enc, ts_tq, ts_acc, enc_dofs, spr_dofs, spr_coef,
                       acc_dofs, acc_coef, enc, tq, acc)
    return enc, tq, acc


@njit(cache=True, _nrt=False)
def _true_signals_into(tt, q_prev, v_prev, a_prev, q, v, a, ts_enc, ts_tq, ts_acc, enc_dofs, spr_dofs, spr_coef,
                       acc_dofs, acc_coef, enc, tq, acc):
    """true_signals into enc, tq, acc (acc zeroed), without reference counting (see dynamics.kernel)."""
    i = 0
    for s in range(ts_enc.shape[0]):
        i = _interval(tt, i, ts_enc[s])
        h = tt[i + 1] - tt[i]
        x = (ts_enc[s] - tt[i]) / h
        h00 = (1 + 2 * x) * (1 - x) ** 2
        h10 = x * (1 - x) ** 2
        h01 = x * x * (3 - 2 * x)
        h11 = x * x * (x - 1)
        for c in range(enc_dofs.shape[0]):
            d = enc_dofs[c]
            enc[s, c] = (h00 * _state(q_prev, q, i, d) + h10 * h * _state(v_prev, v, i, d)
                         + h01 * _state(q_prev, q, i + 1, d) + h11 * h * _state(v_prev, v, i + 1, d))
    i = 0
    for s in range(ts_tq.shape[0]):
        i = _interval(tt, i, ts_tq[s])
        w = (ts_tq[s] - tt[i]) / (tt[i + 1] - tt[i])
        for c in range(spr_dofs.shape[0]):
            di, dj = spr_dofs[c, 0], spr_dofs[c, 1]
            t0 = _coupling_torque(q_prev, v_prev, q, v, i, di, dj, spr_coef[c])
            t1 = _coupling_torque(q_prev, v_prev, q, v, i + 1, di, dj, spr_coef[c])
            tq[s, c] = t0 * (1.0 - w) + t1 * w
    i = 0
    for s in range(ts_acc.shape[0]):
        i = _interval(tt, i, ts_acc[s])
        w = (ts_acc[s] - tt[i]) / (tt[i + 1] - tt[i])
        for ax in range(2):
            a0 = 0.0
            a1 = 0.0
            for c in range(acc_dofs.shape[0]):
                d = acc_dofs[c]
                a0 += acc_coef[c, ax] * _state(a_prev, a, i, d)
                a1 += acc_coef[c, ax] * _state(a_prev, a, i + 1, d)
            acc[s, ax] = a0 * (1.0 - w) + a1 * w
