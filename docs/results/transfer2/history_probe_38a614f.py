"""The history probe of BENCHMARKS.md ("The episode's mean frame beside each frame"), as it
ran at commit 38a614f (the code it imports was reverted after it): the heatmaps history
run's target error on 150 held-out broad episodes x 8 frames, with each frame's history
mean and with the frame given as its own mean, by how many frames the mean holds.

    python docs/results/transfer2/history_probe_38a614f.py   # at commit 38a614f
"""
import json, numpy as np, torch
import reach
from reach.agents.heatmaps import episode_starts, with_history
from reach.agents.student import build_network
from reach.agents.transfer import network_arguments
from reach.runs.checkpoint import load_checkpoint, load_into
from reach.runs.config import agent_config_from, env_kwargs_from
from reach.runs.rundir import RunDir
from reach.training.supervised import collect_frames, episode_seeds_for
from pathlib import Path
def main():
    torch.set_num_threads(2)
    run = Path("runs/heatmaps-160-hist-s0")
    config = RunDir(run).read_config()
    args = network_arguments(config["image_size"], 3, agent_config_from(config))
    net = build_network(args); load_into(net, load_checkpoint(run/"checkpoints/latest.pt")["agent_state"]["net"], run)
    kw = env_kwargs_from(config, "randomized-broad")
    fr = collect_frames(config["task"], kw, episode_seeds_for(100, 150, 1500), 8, 0.2, 100, 2)
    starts = episode_starts(fr.episode); idx = np.arange(len(fr))
    hist = with_history(fr.images, starts, idx, 8)
    same = np.concatenate([fr.images, fr.images], axis=-1)
    k = idx - starts
    for name, imgs in (("history", hist), ("frame as its own mean", same)):
        found, _ = net.locate(imgs, fr.colors)
        e = np.linalg.norm(found[:, 4] - fr.pixels[:, 4], axis=1) * 64 / 160
        print(name, "all: median %.2f mean %.2f miss>4px %.3f" % (np.median(e), e.mean(), (e > 4).mean()))
        print("  miss>4px by frames in the mean:", [round(float((e[k == j] > 4).mean()), 3) for j in range(8)])
    
if __name__ == "__main__":
    main()
