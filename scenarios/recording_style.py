"""Units, labels and colours of recorded channels: one convention for every recording.

A channel's unit is read from its name's suffix (`docs/conventions.md`: `speed_kph`,
`heading_error_deg`, `normal_load_0_n`), so a plot can hold one unit only and say which.
Colours are the Okabe-Ito palette (safe for the common colour-vision deficiencies); truth,
estimate, its +/-2 sigma band and the error have fixed colours in every recording, and the
other series of one plot take distinct palette colours in a fixed order (no automatic colours
that collide).
"""

from __future__ import annotations

# Longest suffix first: `_mps2` before `_mps` before `_s`.
UNITS: tuple[tuple[str, str], ...] = (
    ("_mps2", "m/s²"),
    ("_mps3", "m/s³"),
    ("_degps", "deg/s"),
    ("_radps", "rad/s"),
    ("_mps", "m/s"),
    ("_kph", "km/h"),
    ("_deg", "deg"),
    ("_rad", "rad"),
    ("_rpm", "rpm"),
    ("_bar", "bar"),
    ("_gps", "g/s"),
    ("_nm", "N m"),
    ("_ms", "ms"),
    ("_1pm", "1/m"),
    ("_m", "m"),
    ("_s", "s"),
    ("_n", "N"),
    ("_g", "g"),
)
FLAG_WORDS = ("fallback", "active", "gear", "valid", "id")

TRUTH = (230, 159, 0)  # orange
ESTIMATE = (0, 114, 178)  # blue
BAND = (86, 180, 233)  # sky blue, drawn thinner
ERROR = (213, 94, 0)  # vermillion
PALETTE = (
    (0, 158, 115),  # bluish green
    (204, 121, 167),  # reddish purple
    (240, 228, 66),  # yellow
    (86, 180, 233),  # sky blue
    (213, 94, 0),  # vermillion
    (0, 114, 178),  # blue
    (230, 159, 0),  # orange
    (190, 190, 190),  # grey (the palette's black, visible on the viewer's dark background)
)
# The front-vehicle prediction methods (estimation.lead_prediction), one colour each.
METHOD_COLOURS = {
    "car_following": (0, 158, 115),
    "constant_acceleration": (204, 121, 167),
    "constant_speed": (86, 180, 233),
}
MEASURED = (240, 240, 240)  # the measured quantity a prediction is compared with: white, wide


# Names whose suffix reads as another unit: the lane keeper's offset integral is in m s.
UNIT_OVERRIDES = {"offset_integral_ms": "m s"}


def unit_of(name: str) -> str:
    """The unit of a channel from its last path part's suffix; "1" for flags, counts and
    dimensionless values."""
    leaf = name.rsplit("/", 1)[-1]
    if leaf in UNIT_OVERRIDES:
        return UNIT_OVERRIDES[leaf]
    for suffix, unit in UNITS:
        if leaf.endswith(suffix):
            return unit
    return "1"


def label_of(name: str) -> str:
    """A readable series name: the last path part without its unit suffix (`front_gap_m` ->
    `front gap`)."""
    leaf = name.rsplit("/", 1)[-1]
    for suffix, _ in UNITS:
        if leaf.endswith(suffix) and len(leaf) > len(suffix):
            leaf = leaf[: -len(suffix)]
            break
    return leaf.replace("_", " ")


def series_unit(entity: str) -> str:
    """The unit of a recording entity: of the quantity for `estimates/<q>/...`,
    `errors/<q>/...`, `innovations/<q>/...` and `overlay/<q>/<run>`; m/s for prediction fans."""
    parts = entity.split("/")
    if parts[0] in ("estimates", "errors", "innovations", "overlay") and len(parts) > 2:
        return unit_of(parts[1])
    if parts[:2] == ["lead", "fan"]:
        return "m/s"
    return unit_of(entity)


def is_flag(name: str) -> bool:
    """0/1 flags, gear numbers and ids: drawn as points, in their own plot."""
    words = set(name.rsplit("/", 1)[-1].split("_"))
    return unit_of(name) == "1" and bool(words & set(FLAG_WORDS))


def titled(title: str, unit: str) -> str:
    """A plot title with its unit (rerun's time-series axes carry no label)."""
    return f"{title} [{unit}]" if unit != "1" else title
