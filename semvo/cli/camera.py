"""`semvo calib`, `semvo unfold`, `semvo fold`: a camera's calibration, and images mapped
between the annulus and the panorama."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from semvo.cli.common import Commands
from semvo.errors import SemvoError


def add_commands(commands: Commands) -> None:
    """Add `calib`, `unfold` and `fold`."""
    calib_parser = commands.add(
        "calib",
        "describe a calibration and convert it to semvo's calib.yaml",
        "semvo calib calib_results.txt --to calib.yaml\n"
        "  semvo calib calib_results.txt --annulus-from frame.png --to calib.yaml",
        calib,
    )
    calib_parser.add_argument(
        "calibration", type=Path, help="calib.yaml, OCamCalib calib_results.txt, camodocal or Kimera YAML"
    )
    calib_parser.add_argument("--to", type=Path, metavar="CALIB_YAML", help="write it as calib.yaml here")
    calib_parser.add_argument(
        "--annulus-from", type=Path, metavar="IMAGE",
        help="measure the annulus (centre, inner and outer radius of the lit ring between the dark "
        "centre and the dark outside) from a real frame of this camera, for a PAL calibration that has "
        "none (OCamCalib's calib_results.txt carries none)",
    )

    unfold_parser = commands.add(
        "unfold",
        "unfold an annular image into a panorama (360 deg wide, sky up)",
        "semvo unfold frame.png --calib calib.yaml -o panorama.png --width 2048",
        unfold,
    )
    _add_remap_arguments(unfold_parser, "IMAGE", "annular camera image")
    unfold_parser.add_argument("--width", type=int, default=2048, help="panorama width, px (default 2048)")
    unfold_parser.add_argument(
        "--height", type=int, help="panorama height, px (default: square angular pixels)"
    )

    fold_parser = commands.add(
        "fold",
        "fold a panorama back onto the annular image (inverse of unfold)",
        "semvo fold panorama.png --calib calib.yaml -o annular.png",
        fold,
    )
    _add_remap_arguments(fold_parser, "PANORAMA", "panorama image; its size sets the mapping")


def _add_remap_arguments(parser: argparse.ArgumentParser, metavar: str, what: str) -> None:
    parser.add_argument("input", type=Path, metavar=metavar, help=what)
    parser.add_argument("--calib", type=Path, required=True, help="camera calibration file")
    parser.add_argument("-o", "--output", type=Path, required=True, help="output PNG")
    parser.add_argument(
        "--labels",
        action="store_true",
        help="the input is a label map: nearest neighbour, 255 where nothing maps",
    )
    parser.add_argument(
        "--band",
        type=float,
        nargs=2,
        metavar=("MIN_DEG", "MAX_DEG"),
        help="angles from the optical axis the panorama covers (default: the calibration's valid band)",
    )


def warn_without_annulus(camera, calibration: Path) -> None:
    """One line on stderr when `camera` is a PAL (OCamCalib) model with no annulus: its field of
    view and panoramas then span the whole image circle, dark centre and outside included."""
    from semvo.camera import OCamCamera

    if isinstance(camera, OCamCamera) and camera.annulus is None:
        print(f"warning: {calibration}: no annulus in this PAL calibration, so the whole image circle is "
              f"used; measure it with `semvo calib {calibration} --annulus-from IMAGE --to calib.yaml`",
              file=sys.stderr)


def _measure_annulus(camera, calibration: Path, image_path: Path) -> None:
    """Give `camera` the annulus measured from the frame `image_path` (semvo.io.annulus)."""
    from semvo.camera import OCamCamera
    from semvo.io import read_image
    from semvo.io.annulus import measure_annulus

    if not isinstance(camera, OCamCamera):
        raise SemvoError(f"{calibration}: --annulus-from measures the ring of a PAL (ocam) calibration, "
                         f"not of a {camera.model} one")
    image = read_image(image_path)
    if image.shape[:2] != (camera.height, camera.width):
        raise SemvoError(f"{image_path}: image is {image.shape[1]}x{image.shape[0]}, the calibration "
                         f"{calibration} says {camera.width}x{camera.height}")
    try:
        annulus = measure_annulus(image, str(image_path))
    except ValueError as exc:
        raise SemvoError(str(exc)) from None
    camera.set_annulus((annulus.r_min, annulus.r_max), annulus.center)
    print(f"annulus measured from {image_path}: r = {annulus.r_min:g}..{annulus.r_max:g} px around "
          f"({annulus.center[0]:.2f}, {annulus.center[1]:.2f})")


def calib(args: argparse.Namespace, quiet: bool = False) -> int:
    from semvo.camera import load_calibration, save_calibration

    camera = load_calibration(args.calibration)
    if args.annulus_from is not None:
        _measure_annulus(camera, args.calibration, args.annulus_from)
    else:
        warn_without_annulus(camera, args.calibration)
    print(camera.describe())
    if args.to is not None:
        save_calibration(camera, args.to)
        print(f"wrote {args.to}")
    return 0


def _panorama(args: argparse.Namespace, camera, width: int, height: int | None):
    """The Panorama of `camera` at `width` x `height` px over `--band` (or the valid band)."""
    from semvo.camera import Panorama

    try:
        return Panorama.for_camera(camera, width, height, tuple(args.band) if args.band else None)
    except ValueError as exc:
        raise SemvoError(f"{args.calib}: {exc}") from exc


def _read_input(args: argparse.Namespace):
    from semvo.io import read_image, read_labels

    return read_labels(args.input) if args.labels else read_image(args.input)


def _check_output(args: argparse.Namespace) -> None:
    """Refuse, before any work, an output that cannot be written or would replace the input."""
    from semvo.io.images import IMAGE_SUFFIXES

    suffixes = (".png",) if args.labels else IMAGE_SUFFIXES
    if args.output.suffix.lower() not in suffixes:
        raise SemvoError(f"{args.output}: the output must be a {' or '.join(suffixes)} file")
    if args.output.resolve() == args.input.resolve():
        raise SemvoError(f"{args.output}: the output would overwrite the input")


def _check_panorama_size(width: int, height: int | None) -> None:
    from semvo.camera.calib_io import MAX_IMAGE_SIDE

    for name, value in (("--width", width), ("--height", height)):
        if value is not None and not 16 <= value <= MAX_IMAGE_SIDE:
            raise SemvoError(f"{name} must be from 16 to {MAX_IMAGE_SIDE} px, got {value}")


def _write_output(args: argparse.Namespace, image) -> None:
    from semvo.io import write_image, write_labels
    from semvo.io.output import make_folder

    make_folder(args.output.parent)
    (write_labels if args.labels else write_image)(args.output, image)
    print(f"wrote {args.output} ({image.shape[1]}x{image.shape[0]})")


def unfold(args: argparse.Namespace, quiet: bool = False) -> int:
    from semvo.camera import load_calibration

    _check_output(args)
    _check_panorama_size(args.width, args.height)
    camera = load_calibration(args.calib)
    warn_without_annulus(camera, args.calib)
    image = _read_input(args)
    if image.shape[:2] != (camera.height, camera.width):
        raise SemvoError(
            f"{args.input}: image is {image.shape[1]}x{image.shape[0]}, the calibration "
            f"{args.calib} says {camera.width}x{camera.height}"
        )
    panorama = _panorama(args, camera, args.width, args.height)
    _write_output(args, panorama.unfold_labels(image) if args.labels else panorama.unfold(image))
    return 0


def fold(args: argparse.Namespace, quiet: bool = False) -> int:
    from semvo.camera import load_calibration

    _check_output(args)
    camera = load_calibration(args.calib)
    warn_without_annulus(camera, args.calib)
    image = _read_input(args)
    height, width = image.shape[:2]
    if width < 16 or height < 4:
        raise SemvoError(f"{args.input}: a {width}x{height} panorama is too small to fold")
    panorama = _panorama(args, camera, width, height)
    _write_output(args, panorama.fold_labels(image) if args.labels else panorama.fold(image))
    return 0
