# GAP's confidence threshold, as in the paper's appendix figure (net saved / perturbed vs c_thresh).
# initiative sweep configs/cthresh.yaml --jobs 2
name: cthresh
robots: [gap]
users: [scripted]
households: [A, B, C]
seeds: [0]
grid:
  c_thresh: [0.02, 0.05, 0.1, 0.2, 0.3, 0.5]
