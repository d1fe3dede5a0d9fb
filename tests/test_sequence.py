"""Reference sequences read without Blender: image files, a movie, the analysed cache."""

import cv2
import numpy as np
import pytest

from core.sequence import (ImageSequence, MovieSequence, ReferenceCache, open_sequence,
                           reference_bytes, reference_from_pixels)
from fixtures.sequences import moving_sequence


@pytest.fixture(scope="module")
def shot():
    return moving_sequence("pan", n_frames=6, size=96, first=11)


def test_a_folder_a_pattern_and_one_file_name_the_same_frames(shot, tmp_path):
    shot.write_pngs(tmp_path)
    (tmp_path / "notes.txt").write_text("not a frame")
    for source in (tmp_path, tmp_path / "frame_####.png", tmp_path / "frame_%04d.png",
                   tmp_path / "frame_0013.png"):
        seq = ImageSequence(source)
        assert seq.frames == shot.numbers
        for n in shot.numbers:
            np.testing.assert_array_equal(seq(n), shot.frame(n))     # PNG is lossless


def test_a_missing_frame_or_folder_says_what_is_there(shot, tmp_path):
    shot.write_pngs(tmp_path)
    seq = open_sequence(tmp_path / "frame_####.png")
    with pytest.raises(ValueError, match="frames 11-16"):
        seq(40)
    with pytest.raises(ValueError, match="No numbered image files"):
        ImageSequence(tmp_path / "elsewhere")


def test_a_movie_is_read_in_order_and_by_jumps(shot, tmp_path):
    path = tmp_path / "shot.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 24, (96, 96))
    assert writer.isOpened()
    for rgb in shot.frames:
        writer.write(np.ascontiguousarray(rgb[:, :, ::-1]))
    writer.release()
    movie = open_sequence(path, first=11)
    assert isinstance(movie, MovieSequence) and movie.frames == shot.numbers

    def psnr(a, b):
        return 10 * np.log10(255.0 ** 2 / np.mean((a.astype(float) - b) ** 2))

    in_order = [movie(n) for n in shot.numbers]
    jumps = [movie(n) for n in (16, 11, 14, 13)]
    for n, rgb in zip(shot.numbers, in_order):
        assert rgb.shape == (96, 96, 3) and psnr(rgb, shot.frame(n)) > 28   # MJPEG is lossy
    np.testing.assert_array_equal(jumps[0], in_order[5])
    np.testing.assert_array_equal(jumps[1], in_order[0])
    np.testing.assert_array_equal(jumps[2], in_order[3])
    with pytest.raises(ValueError, match="not in the movie"):
        movie(17)
    movie.close()


def test_the_cache_keeps_the_newest_references_under_its_budget(shot):
    reads = []

    def reader(n):
        reads.append(n)
        return shot.frame(n)

    one = reference_bytes(reference_from_pixels(shot.frame(11)).analyse())
    cache = ReferenceCache(reader, budget_bytes=int(2.5 * one))
    for n in shot.numbers:
        cache(n).analyse()                 # features make the reference grow after caching
    cache(16)
    assert reads == shot.numbers           # the newest was still there
    assert len(cache) == 2 and 15 in cache and 16 in cache and cache.nbytes <= 2.5 * one
    cache(11)
    assert reads[-1] == 11                 # evicted long ago: read again
    tiny = ReferenceCache(reader, budget_bytes=1)
    assert tiny(12).shape == (96, 96) and len(tiny) == 1   # the newest is always kept


def test_frames_become_references_like_a_still_image(shot):
    from core import Reference

    ref = reference_from_pixels(shot.frame(11))
    still = Reference.from_array(shot.frame(11))
    np.testing.assert_array_equal(ref.rgb, still.rgb)
    assert ref is not still                # not in the global content cache
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        reference_from_pixels(np.zeros((4, 4)))


def test_plates_are_read_by_scene_frame_as_blender_numbers_them(shot, tmp_path):
    """A style's plate numbering (the image user's start, offset, duration, cyclic) reads,
    at each scene frame, the file or movie frame Blender shows there."""
    from core.sequence import PlateNumbers, sequence_frame

    shot.write_pngs(tmp_path)                       # files 11-16
    plates = PlateNumbers(open_sequence(tmp_path / "frame_####.png"), (1, 10, 6, False))
    np.testing.assert_array_equal(plates(1), shot.frame(11))
    np.testing.assert_array_equal(plates(4), shot.frame(14))
    np.testing.assert_array_equal(plates(40), shot.frame(16))     # held after the end
    assert plates.has(3) and plates.plate(3) == 13
    held = PlateNumbers(open_sequence(tmp_path / "frame_####.png"), (1, 0, 6, False))
    assert not held.has(2)                          # plate 2 is not there
    path = tmp_path / "shot.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 24, (96, 96))
    for rgb in shot.frames:
        writer.write(np.ascontiguousarray(rgb[:, :, ::-1]))
    writer.release()
    # a movie starting at scene frame 10 with an offset of 2: frame 11 shows its 4th frame
    movie = PlateNumbers(open_sequence(path), (10, 2, 4, False))
    assert movie.plate(11) == sequence_frame(11, 10, 2, 4, False) == 4
    np.testing.assert_array_equal(movie(11), open_sequence(path)(4))
    assert sequence_frame(9, 1, 0, 4, True) == 1                 # cyclic wraps round
