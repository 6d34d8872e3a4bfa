"""Command-line options of the tracker, shared by ``track``, ``demo`` and ``bench``."""

from __future__ import annotations

import argparse
import math
from dataclasses import replace

from armtrack.errors import UserError
from armtrack.tracking.tracker import TrackerOptions

_DEFAULT = TrackerOptions()
#: ``--colour-space``'s choices as ``ColourOptions.chromaticity``
_COLOUR_SPACES = {"auto": None, "chrominance": False, "chromaticity": True}
#: ``--shadows auto``: the share of the arm the shadow test may take for shadow at the start pose
#: before it is turned off (``TrackerOptions.shadow_arm_share``).
AUTO_SHADOW_ARM_SHARE = 0.2


def add_tracker_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("tracker")
    bg = _DEFAULT.background
    ms = _DEFAULT.measurement
    g.add_argument(
        "--background-frames",
        type=int,
        default=None,
        help="frames of empty scene at the start of the source (default: the setup's [start] frame, else 40)",
    )
    g.add_argument(
        "--t-luma", type=float, default=bg.t_luma, help="luminance threshold T_l, in standard deviations"
    )
    g.add_argument(
        "--t-chroma", type=float, default=bg.t_chroma, help="chrominance threshold T_c, in std devs"
    )
    g.add_argument(
        "--shadows",
        choices=("on", "off", "auto"),
        default="on",
        help="shadow suppression in the foreground mask: on, off, or auto (on unless it takes more "
        f"than {AUTO_SHADOW_ARM_SHARE * 100:.0f}%% of the arm for shadow at the start pose)",  # argparse's %%
    )
    g.add_argument("--no-shadows", action="store_true", help="the same as --shadows off")
    g.add_argument(
        "--compressed",
        choices=("auto", "yes", "no"),
        default=bg.compressed,
        help="whether the video is compressed (JPEG, MJPEG, H.264), whose codec shifts the colours "
        "around a person: auto tells it from the empty scene's frames (its colours' noise gone); "
        "then the colour test allows more",
    )
    g.add_argument("--no-gain", action="store_true", help="do not compensate global gain/exposure changes")
    g.add_argument(
        "--no-white-balance",
        action="store_true",
        help="one global gain, undone on the luminance only, rather than one per colour channel",
    )
    g.add_argument(
        "--shadow-window",
        type=int,
        default=bg.shadow_window_px,
        help="pixels (side of a square) over which the chroma is averaged in the shadow test (1: per pixel)",
    )
    g.add_argument(
        "--shadow-chroma",
        type=float,
        default=bg.shadow_chroma_rel,
        help="how far a shadow's chroma may depart from the background's, as a share of its luminance "
        "(the ambient light's tint; more for sunlight with blue sky, less for a dark sleeve before a "
        "pale wall)",
    )
    g.add_argument(
        "--levels",
        default=",".join(str(f) for f in _DEFAULT.levels),
        help="blur-pyramid factors, coarse to fine (1 = the paper's single level at sigma 1.66 px), for an "
        "arm imaged as by a 640-px camera of 65 degrees 1.3 m from the shoulder; the blurs follow the "
        "setup's image scale (see --fixed-levels)",
    )
    g.add_argument(
        "--fixed-levels",
        action="store_true",
        help="keep the --levels blurs whatever the arm's size in the image (by default they widen for a "
        "larger image or a nearer camera and narrow, down to 1.66 px, for a farther one)",
    )
    g.add_argument(
        "--points-per-edge", type=int, default=ms.points_per_edge, help="contour points per limb edge"
    )
    g.add_argument(
        "--samples-across",
        type=int,
        default=len(ms.offsets),
        help="samples across the contour at each point (the paper's 4), spaced one blur sigma",
    )
    g.add_argument(
        "--limb-profile",
        type=float,
        default=_DEFAULT.station_width_std_px,
        metavar="PX",
        help="how far a limb's width at each place along it may depart from its cone's, pixels (standard "
        "deviation, for the default camera's image scale; 0 = exact cones, as in the paper, whose edges "
        "then also tell depth by the limb's width)",
    )
    g.add_argument(
        "--dark-floor",
        type=float,
        default=(_DEFAULT.colour.dark_floor or 0.0) if _DEFAULT.colour is not None else 0.0,
        metavar="F",
        help="a limb's colour mask leaves out pixels darker than F times the luminance below which 5%% "
        "of its own pixels lay when it was learned (in deep shade every colour looks grey; 0 = none)",
    )
    g.add_argument(
        "--colour-space",
        choices=sorted(_COLOUR_SPACES),
        default="auto",
        help="the colour masks' colours: chromaticity (chrominance over luminance, which shading leaves "
        "alone), chrominance, or auto (the default): chromaticity where it tells the arm from the rest "
        "of the body clearly better at the start (docs/investigations.md, "
        '"The colour space, chosen at the start")',
    )
    g.add_argument(
        "--accel-density",
        type=float,
        default=_DEFAULT.dynamics.accel_density,
        help="random-walk density of the joint-velocity model, rad^2/s^3",
    )
    g.add_argument(
        "--velocity-damping",
        type=float,
        default=_DEFAULT.dynamics.velocity_damping,
        help="rate at which the joint velocities decay toward rest, 1/s (0 = the paper's random walk)",
    )
    g.add_argument(
        "--mirror-check",
        type=int,
        default=_DEFAULT.mirror_every or 0,
        metavar="N",
        help="every N frames, try the estimate's mirror images in depth and take one that explains clearly "
        "more of the image (0 = off; 8 was measured: a few points more frames tracked, about 1.5 ms a frame)",
    )
    g.add_argument(
        "--no-jump-check",
        action="store_true",
        help="where a frame's update takes a limb across to its other branch in depth, do not refine the "
        "predicted branch's mirror images beside it (the check runs on about 1 frame in 75 at natural speed)",
    )


def tracker_options_from_args(args: argparse.Namespace) -> TrackerOptions:
    try:
        levels = tuple(int(v) for v in str(args.levels).split(","))
    except ValueError:
        raise UserError(f"--levels expects factors like 4,2,1, got {args.levels!r}") from None
    if not levels or any(f < 1 or f > 16 for f in levels):
        raise UserError(f"--levels factors must be 1 to 16, got {args.levels!r}")
    if any(a <= b for a, b in zip(levels, levels[1:], strict=False)):
        raise UserError(
            f"--levels go from coarse to fine, each factor below the one before, got {args.levels!r}"
        )
    for name in ("t_luma", "t_chroma", "accel_density"):
        if not 0 < getattr(args, name) < math.inf:
            flag = "--" + name.replace("_", "-")
            raise UserError(f"{flag} must be positive and finite, got {getattr(args, name)}")
    if not 0 <= args.limb_profile < math.inf:
        raise UserError(f"--limb-profile must be zero or a number of pixels, got {args.limb_profile}")
    if not 0.0 <= args.dark_floor < 1.0:
        raise UserError(f"--dark-floor must be a fraction, 0 (none) to below 1, got {args.dark_floor}")
    if not 0 <= args.velocity_damping < math.inf:
        raise UserError(f"--velocity-damping must be zero or positive, got {args.velocity_damping}")
    if args.mirror_check < 0:
        raise UserError(f"--mirror-check must be zero (off) or a number of frames, got {args.mirror_check}")
    if args.points_per_edge < 1 or args.samples_across < 1:
        raise UserError("--points-per-edge and --samples-across must be at least 1")
    if not 1 <= args.shadow_window <= 31 or args.shadow_window % 2 == 0:
        raise UserError(f"--shadow-window must be an odd number of pixels, 1 to 31, got {args.shadow_window}")
    if not 0.0 <= args.shadow_chroma <= 1.0:
        raise UserError(f"--shadow-chroma must be a share of the luminance, 0 to 1, got {args.shadow_chroma}")
    n = args.samples_across
    offsets = tuple(float(k - (n - 1) / 2.0) for k in range(n))
    return replace(
        _DEFAULT,
        background=replace(
            _DEFAULT.background,
            t_luma=args.t_luma,
            t_chroma=args.t_chroma,
            shadow_suppression=not (args.no_shadows or args.shadows == "off"),
            gain_compensation=not args.no_gain,
            white_balance=not args.no_white_balance,
            shadow_window_px=args.shadow_window,
            shadow_chroma_rel=args.shadow_chroma,
            compressed=args.compressed,
        ),
        measurement=replace(_DEFAULT.measurement, points_per_edge=args.points_per_edge, offsets=offsets),
        dynamics=replace(
            _DEFAULT.dynamics, accel_density=args.accel_density, velocity_damping=args.velocity_damping
        ),
        colour=None
        if _DEFAULT.colour is None
        else replace(
            _DEFAULT.colour,
            dark_floor=args.dark_floor or None,
            chromaticity=_COLOUR_SPACES[args.colour_space],
        ),
        levels=levels,
        scale_to_image=not args.fixed_levels,
        station_width_std_px=args.limb_profile or None,
        mirror_every=args.mirror_check or None,
        jump_check_m=None if args.no_jump_check else _DEFAULT.jump_check_m,
        shadow_arm_share=AUTO_SHADOW_ARM_SHARE if args.shadows == "auto" else None,
    )
