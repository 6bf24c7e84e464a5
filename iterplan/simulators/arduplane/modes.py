"""ArduPlane flight-mode numbers (HEARTBEAT custom_mode) and the groups the simulator treats alike."""

MODES = {
    "MANUAL": 0, "CIRCLE": 1, "STABILIZE": 2, "TRAINING": 3, "ACRO": 4, "FBWA": 5, "FBWB": 6, "CRUISE": 7,
    "AUTOTUNE": 8, "AUTO": 10, "RTL": 11, "LOITER": 12, "TAKEOFF": 13, "AVOID_ADSB": 14, "GUIDED": 15,
    "QSTABILIZE": 17, "QHOVER": 18, "QLOITER": 19, "QLAND": 20, "QRTL": 21, "QAUTOTUNE": 22, "QACRO": 23,
    "THERMAL": 24, "LOITERALTQLAND": 25, "AUTOLAND": 26,
}
MODE_NAMES = {v: k for k, v in MODES.items()}
MANUAL, CIRCLE, FBWA, AUTO, RTL, LOITER, TAKEOFF, GUIDED = 0, 1, 5, 10, 11, 12, 13, 15
# modes a plane without Q_ENABLE can be put in by a GCS
SETTABLE_MODES = {0, 1, 2, 3, 4, 5, 6, 7, 8, 10, 11, 12, 13, 15}
STABILISED_MODES = {0, 2, 3, 4, 5, 6, 7, 8}
