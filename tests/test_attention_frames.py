import numpy as np
import pytest

from avsn.perception.attention.frames import MODEL_FRAME_PX, box_mask, model_frame


def test_box_mask_scales_boxes_to_the_model_frame():
    # a box over window pixels 10..19 x 20..29 of a 160 px window covers 20..39 x 40..59 at 320 px
    m = box_mask(np.array([[10, 20, 20, 30]], np.float32), window_px=160)
    assert m.shape == (MODEL_FRAME_PX, MODEL_FRAME_PX) and m.dtype == np.uint8
    ys, xs = np.nonzero(m)
    assert (xs.min(), xs.max(), ys.min(), ys.max()) == (20, 39, 40, 59)
    assert m.sum() == 20 * 20


def test_box_mask_clips_and_handles_no_boxes():
    assert box_mask(np.zeros((0, 4)), 96).sum() == 0
    m = box_mask(np.array([[-5, -5, 3, 3]]), window_px=96, size_px=96)
    assert m.sum() == 9 and m[:3, :3].all()


def test_model_frame_resizes_and_refuses_non_images():
    img = np.full((160, 160, 3), 77, np.uint8)
    out = model_frame(img)
    assert out.shape == (320, 320, 3) and (out == 77).all()
    with pytest.raises(ValueError, match="uint8"):
        model_frame(img.astype(np.float32))
