"""The paper's reported figures, quoted for side-by-side tables (never used to compute anything).

Source: ../shared/paper (LaTeX), Tables I-III and §6 text. Values are (mean, std) across
households; F1 is in [0, 1], the others in percent.
"""

TABLE2 = {  # method -> user -> metric -> (mean, std)
    "slatepro": {"llm": {"net_saved_pct": (2.1, 7.5), "perturbed_pct": (18.1, 3.1), "f1": (0.216, 0.034)},
                 "scripted": {"net_saved_pct": (16.6, 3.0), "perturbed_pct": (11.8, 1.4), "f1": (0.264, 0.043)}},
    "streak": {"llm": {"net_saved_pct": (-159.9, 50.3), "perturbed_pct": (10.6, 10.8), "f1": (0.002, 0.001)},
               "scripted": {"net_saved_pct": (20.3, 7.3), "perturbed_pct": (48.3, 19.0), "f1": (0.296, 0.105)}},
    "plain-llm": {"llm": {"net_saved_pct": (-174.5, 26.5), "perturbed_pct": (62.1, 4.5), "f1": (0.076, 0.022)},
                  "scripted": {"net_saved_pct": (19.5, 4.8), "perturbed_pct": (25.2, 0.8), "f1": (0.310, 0.064)}},
    "gap": {"llm": {"net_saved_pct": (17.7, 1.1), "perturbed_pct": (11.7, 1.9), "f1": (0.388, 0.007)},
            "scripted": {"net_saved_pct": (30.8, 1.8), "perturbed_pct": (10.1, 0.8), "f1": (0.452, 0.024)}},
    "oracle": {"llm": {"net_saved_pct": (44.4, 1.6), "perturbed_pct": (8.2, 1.1), "f1": (0.617, 0.015)},
               "scripted": {"net_saved_pct": (51.3, 0.0), "perturbed_pct": (8.8, 1.9), "f1": (0.651, 0.006)}},
}

# The paper's "offline F1" values 0.634 and 0.677 are the average *precision* of the reference's own offline
# replication (its DESIGN section A-triple-prime: saved reference / STREAK OFFLINE, P / R / F1 averaged over
# A-C); the F1s there are 0.517 and 0.582. Table I compares like with like: precision beside precision.
TABLE1 = {  # method -> {"offline": the paper's printed value (= reference precision), ...}
    "slatepro": {"offline": 0.634, "offline_precision": 0.634, "offline_recall": 0.448, "offline_f1": 0.517,
                 "llm": 0.216, "scripted": 0.264},
    "streak": {"offline": 0.677, "offline_precision": 0.677, "offline_recall": 0.511, "offline_f1": 0.582,
               "llm": 0.002, "scripted": 0.296},
}

TABLE3 = {  # method -> setting -> metric -> (mean, std); scripted user
    "slatepro": {"test_only": {"net_saved_pct": (24.2, 5.4), "perturbed_pct": (10.8, 3.0), "f1": (0.345, 0.071)},
                 "training": {"net_saved_pct": (16.6, 3.0), "perturbed_pct": (11.8, 1.4), "f1": (0.264, 0.043)}},
    "streak": {"test_only": {"net_saved_pct": (0.4, 0.6), "perturbed_pct": (66.3, 57.4), "f1": (0.009, 0.015)},
               "training": {"net_saved_pct": (20.3, 7.3), "perturbed_pct": (48.3, 19.0), "f1": (0.296, 0.105)}},
    "gap": {"test_only": {"net_saved_pct": (36.1, 1.8), "perturbed_pct": (16.0, 0.7), "f1": (0.496, 0.022)},
            "training": {"net_saved_pct": (30.8, 1.8), "perturbed_pct": (10.1, 0.8), "f1": (0.452, 0.024)}},
}

GAP_SPLIT = {  # user -> share of future-goal moves, precision current, precision future
    "scripted": {"future_share": 0.328, "precision_current": 0.80, "precision_future": 0.64},
    "llm": {"future_share": 0.253, "precision_current": 0.62, "precision_future": 0.53},
}

ACCEPTED_ONLY = {"net_saved_pct_delta": -14.3, "perturbed_pct_delta": +19.1}  # scripted user, vs main

C_THRESH = 0.1  # the paper's choice: "saves the most user actions with relatively few perturbed actions"

# ---- The reference harness's own tables (Maithili/GAP DESIGN.md section 13 and results_final/, as set out in
# shared/notes/reference-harness.md section 8): the figures the paper protocol is compared with.
REFERENCE_TABLE2 = {  # current results_final/ (DESIGN 13 A); user -> metric -> (mean, sample sd)
    "slatepro": {"llm": {"net_saved_pct": (2.1, 7.5), "perturbed_pct": (18.1, 3.1), "f1": (0.216, 0.034)},
                 "scripted": {"net_saved_pct": (16.6, 3.0), "perturbed_pct": (11.8, 1.4), "f1": (0.264, 0.043)}},
    "streak": {"llm": {"net_saved_pct": (-159.9, 50.3), "perturbed_pct": (10.6, 10.8), "f1": (0.002, 0.001)},
               "scripted": {"net_saved_pct": (20.3, 7.3), "perturbed_pct": (48.3, 19.0), "f1": (0.296, 0.105)}},
    "plain-llm": {"llm": {"net_saved_pct": (-224.7, 10.7), "perturbed_pct": (88.6, 8.3), "f1": (0.078, 0.004)},
                  "scripted": {"net_saved_pct": (22.3, 2.4), "perturbed_pct": (26.0, 0.4), "f1": (0.356, 0.026)}},
    "nopa": {"llm": {"net_saved_pct": (-12.5, 7.5), "perturbed_pct": (5.2, 0.1), "f1": (0.154, 0.029)},
             "scripted": {"net_saved_pct": (11.8, 1.9), "perturbed_pct": (8.0, 0.8), "f1": (0.198, 0.034)}},
    "gap": {"llm": {"net_saved_pct": (20.3, 2.9), "perturbed_pct": (12.3, 1.9), "f1": (0.412, 0.042)},
            "scripted": {"net_saved_pct": (33.6, 3.3), "perturbed_pct": (10.5, 1.0), "f1": (0.485, 0.042)}},
    "oracle": {"llm": {"net_saved_pct": (44.4, 1.6), "perturbed_pct": (8.2, 1.1), "f1": (0.617, 0.015)},
               "scripted": {"net_saved_pct": (51.3, 0.0), "perturbed_pct": (8.8, 1.9), "f1": (0.651, 0.006)}},
}
# the reference cells' counts per household come with their windows (data/reference_windows.json)
# the paper's own (older) GAP row where it differs from the reference's current one
REFERENCE_OLDER = {"gap": {"scripted": {"net_saved_pct": (30.8, 1.8), "perturbed_pct": (10.1, 0.8), "f1": (0.452, 0.024)},
                           "llm": {"net_saved_pct": (17.7, 1.1), "perturbed_pct": (11.7, 1.9), "f1": (0.388, 0.007)}}}

REFERENCE_ACT_RESET = {  # drift at evaluation only, scripted user (DESIGN 13, paper Table VII left half)
    "slatepro": {"net_saved_pct": (24.2, 5.4), "perturbed_pct": (10.8, 3.0), "f1": (0.345, 0.071)},
    "streak": {"net_saved_pct": (0.4, 0.6), "perturbed_pct": (66.3, 57.4), "f1": (0.009, 0.015)},
    "plain-llm": {"net_saved_pct": (31.2, 2.6), "perturbed_pct": (25.8, 3.5), "f1": (0.440, 0.025)},
    "nopa": {"net_saved_pct": (8.8, 1.1), "perturbed_pct": (3.4, 0.7), "f1": (0.156, 0.015)},
    "gap": {"net_saved_pct": (35.1, 2.3), "perturbed_pct": (17.3, 0.6), "f1": (0.481, 0.032)},
    "oracle": {"net_saved_pct": (54.7, 1.3), "perturbed_pct": (12.4, 2.1), "f1": (0.686, 0.017)},
}

REFERENCE_CTHRESH = {  # GAP, scripted, retrain (figures/cthresh_sweep_summary.csv): net %, hard %, F1 (means)
    0.0: (33.38, 38.21, 0.489), 0.1: (33.61, 10.53, 0.485), 0.2: (27.38, 5.68, 0.417), 0.3: (20.02, 3.05, 0.323),
    0.4: (13.77, 1.58, 0.232), 0.5: (10.47, 0.92, 0.183), 0.6: (8.88, 0.60, 0.159), 0.7: (7.10, 0.31, 0.130),
    0.8: (4.53, 0.20, 0.085), 0.9: (2.68, 0.11, 0.051),
}

REFERENCE_ABLATIONS = {  # GAP, scripted, retrain (results_final/ablation_*, recomputed with its ledger): means
    "full": (33.6, 10.5, 0.485), "no particle filter": (31.9, 13.5, 0.463),
    "no precedence gate": (35.0, 13.0, 0.502), "no prep branch": (30.1, 7.9, 0.443),
    "no acceptance gate": (35.9, 16.0, 0.503), "no build-upon credit": (33.2, 12.2, 0.478),
}


# What differs between each method and the reference's cell, for a run without the measured chain: where the
# reproduce has measured a method's chain (experiments/chain.py), the report prints the line generated from it
# instead (docs/protocols.md gives the evidence for each).
PAPER_CAUSES = {
    "oracle": "none: the same harness and the same rule; every count of every 5-day window equals the reference's",
    "gap": "our GAP with its shipped knobs (lead-time gate, our acceptance estimate and precedence factor, the "
           "offline curator, training on all moves), not the reference's cell (no lead gate, acceptance gate with "
           "build-upon, AB0 training, a gpt-4o curator); the row below is our GAP with the reference's knobs",
    "gap-harness": "the reference's knobs on our GAP: what remains is our offline curator (the reference's is "
                   "gpt-4o), the days it learns from (the reference's harness keeps only the robot moves the "
                   "person skipped; ours judges its moves from what followed them), its transformer's history and "
                   "training (docs/gap-harness.md)",
    "slatepro": "a re-implementation trained on the loop's own observations (a first fit, then 5 warm-started "
                "epochs per round), acting 6 ticks ahead at confidence > 0.5 with no activity input; the reference "
                "reads only the architecture from its checkpoint (no weights) and trains a fresh model each round "
                "(up to 450 epochs, patience 40), acts one tick ahead at confidence >= 0 with the schedule's "
                "activity as input, and emits every candidate (no per-tick cap applies to either under the paper "
                "protocol)",
    "streak": "ours acts one tick ahead at confidence > 0.5, with EWC and rehearsal, early stopping and batch 256; "
              "the reference acts three ticks ahead at confidence >= 0, learns with L2 on each new 5-day window for "
              "500 epochs at batch 1, and floods self-churning moves on B and C (no per-tick cap applies to either "
              "under the paper protocol)",
    "nopa": "our NOPA segments episodes itself and keeps one destination per object (docs/nopa.md); the "
            "reference cuts episodes at the data set's activity boundaries and counts realised moves",
    "markov": "no reference counterpart",
}
