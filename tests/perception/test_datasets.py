"""Data-set loaders: synthetic copies of each layout, then the shipped sets (``LOOM_DATA``)."""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from perception.evaluation import datasets
from perception.evaluation.datasets import (
    DATASET_NAMES,
    LayoutNotFound,
    Sample,
    SizeMismatch,
    load_dataset,
    open_dataset,
    read_soft_mask,
)
from perception.evaluation.metrics import dice, panoptic_quality, pq_dlo
from tests.conftest import require_data

H, W = 12, 16


def write(path: Path, array: np.ndarray) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".npy":
        np.save(path, array)
    else:
        assert cv2.imwrite(str(path), array), path
    return path


def image(h: int = H, w: int = W) -> np.ndarray:
    return np.full((h, w, 3), 90, np.uint8)


def route(rows: slice, colour: tuple[int, int, int] = (0, 200, 30)) -> np.ndarray:
    label = np.zeros((H, W, 3), np.uint8)
    label[rows, 2:14] = colour
    return label


def make_bwh(root: Path) -> Path:
    for stem in ("b2_1", "b2_10", "b2_2", "b3_0"):
        write(root / "imgs" / f"{stem}.jpg", image())
        mask = np.zeros((H, W), np.uint8)
        mask[1:9, 1:15] = 255
        write(root / "masks" / f"{stem}.png", mask)
        write(root / "masks_r101" / f"{stem}.png", mask // 2)
        write(root / "labels" / f"{stem}_0.png", route(slice(2, 4)))
        write(root / "labels" / f"{stem}_1.png", route(slice(2, 8), (255, 0, 0)))
    write(root / "imgs" / "b2_5.jpg", image())  # no mask, no labels
    write(root / "imgs" / "notes.png", image())  # not named like a sample
    write(root / "masks" / "b9_9.png", np.zeros((H, W), np.uint8))  # no image
    return root


class TestBWH:
    def test_samples_in_natural_order_with_routes(self, tmp_path: Path) -> None:
        ds = open_dataset("BWH", make_bwh(tmp_path / "BWH"))
        assert ds.names == ("b2_1", "b2_2", "b2_10", "b3_0")
        assert ds.tiers == {"b2": 3, "b3": 1}
        sample = ds["b2_10"]
        assert isinstance(sample, Sample)
        assert (sample.name, sample.tier, sample.shape) == ("b2_10", "b2", (H, W))
        assert sample.image.shape == (H, W, 3) and sample.image.dtype == np.uint8
        assert sample.gt_mask.dtype == bool and sample.gt_mask.sum() == 8 * 14
        assert [int(r.sum()) for r in sample.instances] == [2 * 12, 6 * 12]  # overlapping
        assert set(sample.masks) == {"r101"}
        assert sample.masks["r101"].name == "b2_10.png"

    def test_partners_missing_are_warned_not_fatal(self, tmp_path: Path) -> None:
        ds = open_dataset("bwh", make_bwh(tmp_path / "BWH"))
        text = "\n".join(ds.warnings)
        assert "b2_5.jpg: skipped, no mask" in text
        assert "notes.png: ignored" in text
        assert "mask 'b9_9' ignored" in text
        assert len(list(load_dataset("bwh", tmp_path / "BWH"))) == 4

    def test_arrays_are_read_only(self, tmp_path: Path) -> None:
        sample = open_dataset("bwh", make_bwh(tmp_path / "BWH"))[0]
        for array in (sample.image, sample.gt_mask, *sample.instances):
            assert not array.flags.writeable

    def test_loads_lazily(self, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
        root = make_bwh(tmp_path / "BWH")
        reads: list[str] = []
        real = cv2.imread

        def counting(path: str, *args: int) -> np.ndarray | None:
            reads.append(path)
            return real(path, *args)

        monkeypatch.setattr(datasets.cv2, "imread", counting)
        samples = load_dataset("bwh", root)
        assert reads == []
        next(samples)
        assert len(reads) == 1 + 1 + 2  # image, mask, two routes

    def test_size_mismatch_names_the_file(self, tmp_path: Path) -> None:
        root = make_bwh(tmp_path / "BWH")
        write(root / "labels" / "b2_2_1.png", np.zeros((H, W + 1, 3), np.uint8))
        ds = open_dataset("bwh", root)
        assert ds["b2_1"].name == "b2_1"
        with pytest.raises(SizeMismatch, match=r"b2_2_1\.png: 17×12 px"):
            ds["b2_2"]


class TestEWD:
    def make(self, root: Path, *, w: int = W) -> Path:
        label = np.zeros((H, w, 4), np.uint8)
        label[..., 3] = 255
        label[1:3, :, :3] = (10, 20, 200)
        label[5:7, :, :3] = (0, 0, 1)  # dark, but not black: a wire
        for stem in ("c1_0", "c3_2"):
            write(root / "test_imgs" / f"{stem}.png", image(w=w))
            write(root / "test_labels" / f"{stem}.png", label)
            write(root / "test_masks_r101" / f"{stem}.png", np.zeros((H, W), np.uint8))
        write(root / "test_masks_r50" / "c1_0.png", np.zeros((H, W), np.uint8))
        write(root / "test_imgs" / "c2_9.png", image())  # no label image
        return root

    def test_one_instance_per_colour(self, tmp_path: Path) -> None:
        ds = open_dataset("ewd", self.make(tmp_path / "EWD", w=W - 1))
        assert ds.names == ("c1_0", "c3_2")
        sample = ds[0]
        assert sample.shape == (H, W - 1)
        assert len(sample.instances) == 2
        assert sorted(int(m.sum()) for m in sample.instances) == [2 * (W - 1)] * 2
        assert (sample.gt_mask == np.logical_or(*sample.instances)).all()
        assert set(sample.masks) == {"r50", "r101"}
        assert set(ds[1].masks) == {"r101"}
        assert any("no r50 soft mask" in w for w in ds.warnings)
        assert any("c2_9.png: skipped, no label image" in w for w in ds.warnings)

    def test_soft_masks_are_fitted_to_the_image(self, tmp_path: Path) -> None:
        sample = open_dataset("ewd", self.make(tmp_path / "EWD", w=W - 1))[0]
        soft = read_soft_mask(sample.masks["r101"], shape=sample.shape)
        assert soft.shape == sample.shape and soft.dtype == np.uint8
        assert read_soft_mask(sample.masks["r101"]).shape == (H, W)


class TestSBHC:
    def test_tiers_from_folders(self, tmp_path: Path) -> None:
        root = tmp_path / "SBHC"
        for n in (1, 2):
            for k in (0, 10, 3):
                ids = np.zeros((H, W), np.uint8)
                for i in range(1, n + 1):
                    ids[2 * i : 2 * i + 1, :] = i
                write(root / f"S{n}" / "images" / f"img{k}.jpg", image())
                write(root / f"S{n}" / "gt_labels" / f"img{k}.npy", ids)
                write(root / f"S{n}" / "gt_images" / f"img{k}.png", image(5, 5))
        write(root / "S2" / "gt_labels" / "img99.npy", np.zeros((H, W), np.uint8))
        ds = open_dataset("sbhc", root)
        assert ds.names[:3] == ("S1_img0", "S1_img3", "S1_img10")
        assert ds.tiers == {"s1": 3, "s2": 3}
        for sample in ds:
            assert len(sample.instances) == int(sample.tier[1:])
            assert sample.gt_mask.sum() == sum(int(m.sum()) for m in sample.instances)
        assert any("'img99'" in w for w in ds.warnings)


class TestLABD:
    def test_jpeg_labels_and_orphan_masks(self, tmp_path: Path) -> None:
        root = tmp_path / "LABD_Syn"
        mask = np.zeros((H, W), np.uint8)
        mask[2:8, 2:14] = 255
        write(root / "imgs" / "temp0.png", image())
        write(root / "imgs" / "temp10.jpg", image())
        for stem in ("temp0", "temp10", "temp2"):  # temp2 has no image
            write(root / "masks" / f"{stem}.png", mask)
        write(root / "labels" / "temp0_0.png", route(slice(2, 8), (0, 0, 3)))
        jpeg = np.zeros((H, W, 3), np.uint8)
        jpeg[2:8, 2:8] = (0, 250, 0)  # a route
        jpeg[2:8, 10:14] = (0, 0, 90)  # compression-like smear, below 128
        write(root / "labels" / "temp10_0.jpg", jpeg)
        write(root / "labels" / "temp10_1.png", route(slice(2, 4)))
        ds = open_dataset("labd", root)
        assert ds.names == ("temp0", "temp10")
        assert ds.tiers == {"temp": 2}
        assert int(ds["temp0"].instances[0].sum()) == 6 * 12  # (0, 0, 3) is not black
        jpeg_route = ds["temp10"].instances[0]
        assert jpeg_route[3:7, 3:7].all() and not jpeg_route[:, 10:].any()
        assert any("temp2.png: skipped, no image" in w for w in ds.warnings)


class TestErrors:
    @pytest.mark.parametrize("name", DATASET_NAMES)
    def test_missing_layout_names_the_folder(self, tmp_path: Path, name: str) -> None:
        with pytest.raises(LayoutNotFound, match=re.escape(str(tmp_path))):
            open_dataset(name, tmp_path)

    def test_missing_folder(self, tmp_path: Path) -> None:
        with pytest.raises(LayoutNotFound, match="no such folder"):
            load_dataset("bwh", tmp_path / "absent")

    def test_hint_at_the_set_folder(self, tmp_path: Path) -> None:
        make_bwh(tmp_path / "BWH")
        with pytest.raises(LayoutNotFound, match="did you mean"):
            open_dataset("bwh", tmp_path)

    def test_no_image_of_the_pattern(self, tmp_path: Path) -> None:
        for folder in ("imgs", "masks", "labels"):
            (tmp_path / folder).mkdir()
        write(tmp_path / "imgs" / "photo.jpg", image())
        with pytest.raises(LayoutNotFound, match="no BWH image"):
            open_dataset("bwh", tmp_path)

    def test_unknown_name(self, tmp_path: Path) -> None:
        with pytest.raises(ValueError, match="'xyz'"):
            open_dataset("xyz", tmp_path)


# --------------------------------------------------------------------------- shipped data

SETS = {
    # name: (folder, tiers, instances per image (min, max))
    "bwh": ("BWH", {"b2", "b3", "b4"}, (2, 5)),
    "ewd": ("EWD", {"c1", "c2", "c3"}, (1, 8)),
    "sbhc": ("SBHC", {"s1", "s2", "s3"}, (1, 3)),
    "labd": ("LABD_Syn", {"temp"}, (1, 10)),
}


@pytest.mark.parametrize("name", sorted(SETS))
def test_shipped_set_loads_and_scores_itself_perfectly(loom_data: Path, name: str) -> None:
    folder, tiers, (lo, hi) = SETS[name]
    root = require_data(folder, loom_data / "cvf-dlo" / folder)
    ds = open_dataset(name, root)
    assert ds.warnings == []
    assert set(ds.tiers) == tiers
    for sample in ds:
        h, w = sample.shape
        assert sample.image.shape == (h, w, 3) and sample.image.dtype == np.uint8
        assert sample.gt_mask.shape == (h, w) and sample.gt_mask.any()
        assert lo <= len(sample.instances) <= hi, sample.name
        for inst in sample.instances:
            assert inst.shape == (h, w) and inst.any()
        if name == "sbhc":
            assert len(sample.instances) == int(sample.tier[1:]), sample.name
        if name != "bwh":  # BWH route labels stray a little outside the shipped mask
            assert not (np.logical_or.reduce(sample.instances) & ~sample.gt_mask).any()
        for path in sample.masks.values():
            assert read_soft_mask(path, shape=sample.shape).shape == (h, w)
        assert dice(sample.gt_mask, sample.gt_mask) == 1.0
        assert pq_dlo(sample.instances, sample.instances) == 1.0
        assert panoptic_quality(sample.instances, sample.instances) == 1.0


def test_shipped_quirks(loom_data: Path) -> None:
    cvf = loom_data / "cvf-dlo"
    require_data("SBHC", cvf / "SBHC")
    require_data("EWD", cvf / "EWD")
    img8 = open_dataset("sbhc", cvf / "SBHC")["S2_img8"]  # EXIF-rotated JPEG
    assert img8.shape == (896, 672)
    ewd = open_dataset("ewd", cvf / "EWD")
    # Mostly 640×360, a few 639×360 or 640×359, with labels of the same size.
    odd = {"c1_32": (360, 639), "c3_36": (359, 640)}
    for name in odd.keys() & set(ewd.names):
        assert ewd[name].shape == odd[name]
    assert ewd[0].shape == (360, 640)
    assert set(ewd[0].masks) == {"r50", "r101"}
