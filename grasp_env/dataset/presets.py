"""Dataset presets: how much data, of what kind, as data (JSON), never as code paths.

This room only parses and validates; it imports nothing from the simulator. The shipped presets
live next to it in ``presets/<name>.json`` (`PRESET_NAMES`); a user passes a name or a path to
their own JSON (any field left out takes the default below). A preset carries the gripper its
grasps are simulated with (``"gripper": {...}``, the fields of `grasp_env.gripper.GripperConfig`;
left out or partly given, the rest is the default gripper's) and, through its image size, the
camera (`DatasetPreset.camera`).
"""

from __future__ import annotations

import json
import math
import pathlib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields

from grasp_env.camera import ELEVATIONS_DEG, CameraConfig, CameraRanges
from grasp_env.dataset.clutter_spec import ClutterSpec
from grasp_env.gripper import GripperConfig
from grasp_env.trial import PROTOCOLS
from grasp_env.validation import positive_int

__all__ = ["DatasetPreset", "load_preset", "PRESET_NAMES", "PRESET_DIR"]

PRESET_DIR = pathlib.Path(__file__).with_name("presets")
PRESET_NAMES: tuple[str, ...] = (
    "small",
    "full",
    "diverse",
    "diverse-small",
    "diverse-test",
    "clutter",
    "clutter-small",
)
"""The shipped presets.

- ``small``, ``full``: the 101 tableware objects (VR-Grasping-101; ``full`` takes 42-45 min on
  2 workers).
- ``diverse``: every ``"diverse-train"`` object (1224: the procedural families' 325 and
  Kuka's 899 random_urdfs not ending in 0; no diverse-test or eval-only object), the five
  styles plus ``antipodal``, one demonstration of 1 + 29 grasps per (object, style), 8 views
  per scene: 7344 units, at most 220K grasps. Sized so that it and ``full`` regenerate within
  about 90 minutes on 2 cores. Measured (December 2026, this 2-core machine): 75 sampled
  objects (5 per family, one per size class, 20 of Kuka's) took 3.1 s per object (6 units)
  on one worker, Kuka's 3.8 s, the families' 2.9 s (a large object with no grasp the gripper
  can close on: 0.2 s, an empty unit); every 20th object (62) on 2 workers took 201 CPU-s
  including their build, with about 10.6K grasps and 350 scenes. So ``diverse`` needs about
  4000-4400 CPU-s: 33-37 min on 2 workers, about 210K grasps, 7K scenes, 56K views, 0.8 GB,
  and ``full`` + ``diverse`` about 75-82 min.
- ``diverse-small``: three diverse-train objects (a box, a cylinder, a Kuka object), three
  styles, seconds to generate (the tests').
- ``diverse-test``: every ``"diverse-test"`` object (185: the procedural families' 85 and
  Kuka's 100 random_urdfs ending in 0; never trained on), an evaluation split, so each unit gets
  the balanced evaluation set: styles ``top_down``, ``side``, ``antipodal``, one demonstration
  of 40 grasps (20 successes, 20 failures) per (object, style), 4 views per scene (one per
  elevation): 555 units, at most 22.2K grasps, for the critic's accuracy on never-trained
  objects (``vrgrasp critic evaluate --diverse-data``). Measured (December 2026, this 2-core
  machine, one worker at nice 19 beside a 2-worker generation, CPU time): 12 sampled objects
  (8 of the families', 4 of Kuka's) took 2.3 CPU-s per full object (3 units of 40 grasps;
  0.3-2.1 s a unit, the antipodal style the dearest), Kuka's 1.4-3.8 s, and 0.2-1.7 s an
  object without a scene (18 of the families' 85 are wider than the gripper's 9.5 cm
  everywhere; a thin plate lying flat gave none either). So ``diverse-test`` needs about
  400-580 CPU-s: 3.5-5 min on 2 workers, about 20K grasps, 500 scenes, 2K views, 60 MB.
- ``clutter``: packed and pile scenes of the training objects (the tableware's 80 ``"train"``
  and the 1224 ``"diverse-train"``; never a test or eval-only object), `grasp_env.dataset.clutter`:
  220 units alternating packed and pile, each 8 scenes of 5 objects drawn from its own 10 of
  the pool (the units cover it 1.7 times), one demonstration per object (a style of the six
  drawn per unit and object, 45 trials at most), its 30 perturbations, and every try the
  demonstrator simulated before it (labelled by that trial), and 8 views per scene (2 per
  elevation, 128 x 128, with segmentation). Its size and generation time are measured in the
  dataset guide (``docs/dataset.md``).
- ``clutter-small``: five training objects (two tableware, a box, a cylinder, a Kuka object),
  4 units of one 3-object scene each, two styles, 64 x 64 views: seconds (the tests').
"""
DEFAULT_SCALES: tuple[tuple[float, float], ...] = (
    (0.002, 2.0),
    (0.005, 5.0),
    (0.010, 10.0),
    (0.020, 15.0),
)


@dataclass(frozen=True)
class DatasetPreset:
    """What one dataset holds and how it is drawn.

    Attributes:
        name: A label stored in every shard and the manifest.
        objects: Object names to use (tableware, diverse family or Kuka objects); empty means
            all 101 tableware objects. Each object's split decides how its demonstrations are
            augmented: objects of an evaluation split (``"test"``, ``"diverse-test"``,
            ``"eval-only"``) get the balanced evaluation sets, the others training labels.
        styles: Demonstrator styles (`grasp_env.dataset.demonstrator.STYLES`); one work unit is
            one (object, style) pair.
        demos_per_unit: Demonstrations (= scenes) per training unit.
        test_demos_per_unit: Demonstrations per test-object unit.
        grasps_per_demo: Perturbed grasps per training demonstration (the demonstration grasp
            itself is stored too, flagged `is_demo`).
        test_grasps_per_demo: Grasps per test demonstration (the paper: 100).
        test_successes_per_demo: Of those, successes (the paper: 50; the rest fail).
        test_max_draws: Perturbations simulated at most per test demonstration before it is
            dropped for not filling both quotas.
        perturbation_scales: ((position_sigma_m, angle_sigma_deg), ...) from small to large;
            perturbed grasps cycle through them.
        elevations_deg: Camera elevations rendered per scene, degrees.
        views_per_elevation: Azimuths per elevation (stratified: evenly spaced, random offset).
        image_width: Render width, pixels.
        image_height: Render height, pixels.
        protocol: Trial protocol name (`grasp_env.sim.PROTOCOLS`).
        placement_jitter: Half side of the square of placement points, metres (the env's).
        candidate_samples: Surface samples for the antipodal search per unit.
        max_demo_attempts: Candidates simulated per scene before the scene is given up.
        max_scenes_per_demo: Scenes tried per demonstration before the unit stops short.
        master_seed: Default master seed (the CLI's ``--seed`` overrides it).
        gripper: The gripper the trials simulate and the demonstrators aim for (their widest
            section is `GripperConfig.max_grasp_width`). Defaults to `GripperConfig()`, the
            gripper every preset used before presets carried one.
        camera_ranges: Render every view with its own camera drawn from these ranges
            (`grasp_env.camera.CameraRanges`: distance, field of view, aim height and aim
            offset), for a critic trained under camera variation. The elevations and the
            stratified azimuths stay the preset's, so the data stays organised by elevation;
            the ranges' own elevation and azimuth are not used. None (the default): every view
            is the preset's `camera`, as before presets carried ranges.
        clutter: A clutter dataset's scenes (`grasp_env.dataset.clutter_spec.ClutterSpec`):
            packed and pile scenes of `objects` (the pool; empty means every training object,
            the tableware's ``"train"`` split and ``"diverse-train"``), generated by
            `grasp_env.dataset.clutter`. Each object of a scene gets one demonstration (of a
            style drawn from `styles` per unit and object) and `grasps_per_demo`
            perturbations; `demos_per_unit` and the ``test_*`` fields are not used. None (the
            default): single-object units.
    """

    name: str = "custom"
    objects: tuple[str, ...] = ()
    styles: tuple[str, ...] = ("top_down", "side", "rim", "handle_or_neck", "oblique")
    demos_per_unit: int = 10
    test_demos_per_unit: int = 10
    grasps_per_demo: int = 20
    test_grasps_per_demo: int = 100
    test_successes_per_demo: int = 50
    test_max_draws: int = 600
    perturbation_scales: tuple[tuple[float, float], ...] = DEFAULT_SCALES
    elevations_deg: tuple[float, ...] = ELEVATIONS_DEG
    views_per_elevation: int = 2
    image_width: int = 128
    image_height: int = 128
    protocol: str = "fast"
    placement_jitter: float = 0.03
    candidate_samples: int = 1500
    max_demo_attempts: int = 90
    max_scenes_per_demo: int = 6
    master_seed: int = 0
    gripper: GripperConfig = field(default_factory=GripperConfig)
    camera_ranges: CameraRanges | None = None
    clutter: ClutterSpec | None = None

    def __post_init__(self) -> None:
        from grasp_env.dataset.demonstrator import STYLES  # the style table lives there

        for key in ("objects", "styles", "elevations_deg"):
            object.__setattr__(self, key, tuple(getattr(self, key)))
        scales = tuple((float(p), float(a)) for p, a in self.perturbation_scales)
        object.__setattr__(self, "perturbation_scales", scales)
        object.__setattr__(self, "elevations_deg", tuple(float(e) for e in self.elevations_deg))
        if not self.styles:
            raise ValueError("DatasetPreset.styles must name at least one style")
        bad = [s for s in self.styles if s not in STYLES]
        if bad or len(set(self.styles)) != len(self.styles):
            raise ValueError(
                f"DatasetPreset.styles must be distinct names from {STYLES}, got {self.styles}"
            )
        if len(set(self.objects)) != len(self.objects):
            raise ValueError(f"DatasetPreset.objects has duplicates: {self.objects}")
        ints = (
            "demos_per_unit",
            "test_demos_per_unit",
            "test_grasps_per_demo",
            "test_max_draws",
            "views_per_elevation",
            "image_width",
            "image_height",
            "candidate_samples",
            "max_demo_attempts",
            "max_scenes_per_demo",
        )
        for key in ints:
            object.__setattr__(self, key, positive_int(f"DatasetPreset.{key}", getattr(self, key)))
        for key in ("grasps_per_demo", "test_successes_per_demo", "master_seed"):
            value = positive_int(f"DatasetPreset.{key}", getattr(self, key), minimum=0)
            object.__setattr__(self, key, value)
        if self.camera_ranges is not None:
            if not isinstance(self.camera_ranges, CameraRanges):
                raise ValueError(
                    "DatasetPreset.camera_ranges must be a CameraRanges or None, got "
                    f"{type(self.camera_ranges).__name__}"
                )
            low, high = self.camera_ranges.distance
            if not self.camera.near < low <= high < self.camera.far:
                raise ValueError(
                    f"DatasetPreset.camera_ranges.distance {self.camera_ranges.distance} must lie "
                    f"within the camera's (near, far) = ({self.camera.near}, {self.camera.far})"
                )
        if self.clutter is not None and not isinstance(self.clutter, ClutterSpec):
            raise ValueError(
                "DatasetPreset.clutter must be a ClutterSpec or None, got "
                f"{type(self.clutter).__name__}"
            )
        if not isinstance(self.gripper, GripperConfig):
            raise ValueError(
                f"DatasetPreset.gripper must be a GripperConfig, got {type(self.gripper).__name__}"
            )
        if self.test_successes_per_demo > self.test_grasps_per_demo:
            raise ValueError(
                "DatasetPreset.test_successes_per_demo must not exceed "
                f"test_grasps_per_demo ({self.test_grasps_per_demo}), got "
                f"{self.test_successes_per_demo}"
            )
        if self.test_max_draws < self.test_grasps_per_demo:
            raise ValueError("DatasetPreset.test_max_draws must be >= test_grasps_per_demo")
        if not scales or any(
            not (math.isfinite(p) and math.isfinite(a) and p >= 0 and a >= 0) for p, a in scales
        ):
            raise ValueError(
                "DatasetPreset.perturbation_scales must be non-empty pairs "
                f"(position_m >= 0, angle_deg >= 0), got {self.perturbation_scales}"
            )
        if not self.elevations_deg or any(not 0 < e < 90 for e in self.elevations_deg):
            raise ValueError(
                f"DatasetPreset.elevations_deg must be in (0, 90), got {self.elevations_deg}"
            )
        if not 0.0 <= self.placement_jitter <= 0.1:
            raise ValueError(
                f"DatasetPreset.placement_jitter must be in [0, 0.1] m, got {self.placement_jitter}"
            )
        if self.protocol not in PROTOCOLS:
            raise ValueError(
                f"DatasetPreset.protocol must be one of {sorted(PROTOCOLS)}, got {self.protocol!r}"
            )

    @property
    def views_per_scene(self) -> int:
        """Views rendered per scene."""
        return len(self.elevations_deg) * self.views_per_elevation

    @property
    def camera(self) -> CameraConfig:
        """The camera the views are rendered with: `CameraConfig` at the preset's image size."""
        return CameraConfig(width=self.image_width, height=self.image_height)

    def to_dict(self) -> dict:
        """The preset as a JSON-serialisable dict (lists for tuples, the gripper as a dict)."""
        return json.loads(json.dumps(asdict(self)))

    @classmethod
    def from_dict(cls, data: dict) -> DatasetPreset:
        """Build a preset from a dict, refusing unknown keys.

        Raises:
            ValueError: for unknown keys (also inside ``gripper``) or invalid values.
        """
        if not isinstance(data, dict):
            raise ValueError(f"a preset must be a JSON object, got {type(data).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown preset key(s) {unknown}; known: {sorted(known)}")
        data = dict(data)
        if "perturbation_scales" in data:
            data["perturbation_scales"] = tuple(tuple(s) for s in data["perturbation_scales"])
        if isinstance(data.get("gripper"), Mapping):
            data["gripper"] = GripperConfig.from_dict(data["gripper"])
        if isinstance(data.get("camera_ranges"), Mapping):
            data["camera_ranges"] = CameraRanges.from_dict(data["camera_ranges"])
        if isinstance(data.get("clutter"), Mapping):
            data["clutter"] = ClutterSpec.from_dict(data["clutter"])
        try:
            return cls(**data)
        except TypeError as err:
            raise ValueError(f"bad preset: {err}") from err


def load_preset(preset: str | pathlib.Path | DatasetPreset, **overrides) -> DatasetPreset:
    """A preset by name (`PRESET_NAMES`: ``"small"``, ``"diverse"``, ...), by path, or as is.

    Args:
        preset: The name, a path to a JSON file, or a `DatasetPreset`.
        **overrides: Fields to replace (e.g. ``master_seed=3``).

    Returns:
        The validated preset.

    Raises:
        ValueError: if the name is unknown, the file is missing or the content invalid.
    """
    if isinstance(preset, DatasetPreset):
        data = preset.to_dict()
    else:
        text = str(preset)
        path = PRESET_DIR / f"{text}.json" if text in PRESET_NAMES else pathlib.Path(text)
        try:
            is_file = path.is_file()
        except OSError:  # e.g. a name too long to be a path
            is_file = False
        if not is_file:
            raise ValueError(f"preset must be one of {PRESET_NAMES} or a JSON file, got {text!r}")
        try:
            data = json.loads(path.read_text())
        except ValueError as err:
            raise ValueError(f"preset file {path} is not valid JSON: {err}") from err
    if isinstance(data, dict):
        data.update(overrides)
    return DatasetPreset.from_dict(data)
