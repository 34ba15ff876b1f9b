"""How often OpenCV's default HOG people detector finds the generated ZED-style people.

Renders full 1280x720 frames of both scenes for several seeds, runs HOG on the full frame
(winStride 8, padding 8, scale 1.05), converts each window to the person box inside it and
counts ground-truth people (<= 13 m, >= 60 % visible, >= 128 px tall) matched at IoU >= 0.5
(Jonker-Volgenant assignment). Prints one JSON object.

    python tools/hog_rate.py --seeds 0 1 2 3 4 --frames 45 --step 3
"""
import argparse
import json

import cv2
import numpy as np

from sdp_ros.data import synth_zed
from sdp_ros.evaluation import det_metrics


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument('--seeds', type=int, nargs='+', default=[0, 1, 2, 3, 4])
    ap.add_argument('--frames', type=int, default=45)
    ap.add_argument('--step', type=int, default=3)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    hog = cv2.HOGDescriptor()
    hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
    out = {}
    for scene in ('corridor', 'outdoor'):
        found = total = fp = frames = 0
        for seed in args.seeds:
            _, gen = synth_zed.generate(scene, n_frames=args.frames, seed=seed)
            for i, f in enumerate(gen):
                if i % args.step:
                    continue
                frames += 1
                gt = [o.bbox_xywh for o in f.objects if o.category == 'person'
                      and o.distance_m <= 13 and o.visible_fraction >= 0.6
                      and o.bbox_xywh[3] >= 128]
                rects, _ = hog.detectMultiScale(f.color_bgr, winStride=(8, 8), padding=(8, 8),
                                                scale=1.05)
                pred = [synth_zed.hog_window_to_person_box(r) for r in rects]
                c = det_metrics.match_frame(np.array(pred).reshape(-1, 4),
                                            np.array(gt).reshape(-1, 4), 0.5)
                found += c.tp
                total += len(gt)
                # predictions not matched to a qualifying person and overlapping no person
                people = [o.bbox_xywh for o in f.objects if o.category == 'person']
                if pred:
                    iou = det_metrics.iou_matrix(np.array(pred), np.array(people).reshape(-1, 4))
                    fp += int((iou.max(axis=1, initial=0) < 0.1).sum())
        out[scene] = {'frames': frames, 'people': total, 'found': found,
                      'rate': found / max(total, 1), 'background_false_positives': fp}
    t = sum(v['people'] for v in out.values())
    out['total'] = {'people': t, 'found': sum(v['found'] for v in out.values()),
                    'rate': sum(v['found'] for v in out.values()) / max(t, 1)}
    print(json.dumps(out))


if __name__ == '__main__':
    main()
