"""Read a trial.mcap with the stock decoders (`mcap` and `mcap-protobuf-support`: the file embeds its
protobuf schemas) and plot the tip's normal velocity against time, the DS state's (`vn_ref`) and the
measured one (`vn_meas`), with the contact speed delta.

    wipe run --seed 3 --out logs/seed3
    python examples/plot_normal_velocity.py logs/seed3/trial.mcap --out logs/seed3/normal_velocity.png

Nothing of iiwa_wipe is imported: any MCAP reader sees the same messages (Foxglove included).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # a file, no display
import matplotlib.pyplot as plt  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap_protobuf.decoder import DecoderFactory  # noqa: E402


def read_ticks(path: Path) -> dict[str, list[float]]:
    """t, vn_ref, vn_meas and delta_mps of every /control/tick message (one a 200 Hz control tick)."""
    ticks = {"t": [], "vn_ref": [], "vn_meas": [], "delta_mps": []}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, _, _, message in reader.iter_decoded_messages(topics=["/control/tick"]):
            for key, values in ticks.items():
                values.append(float(getattr(message, key)))
    return ticks


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mcap", type=Path, help="a trial.mcap (wipe run --out DIR, or a campaign's trial folder)")
    parser.add_argument("--out", type=Path, default=Path("normal_velocity.png"))
    args = parser.parse_args(argv)
    ticks = read_ticks(args.mcap)
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(ticks["t"], [1000 * v for v in ticks["vn_ref"]], label="DS state (vn_ref)")
    ax.plot(ticks["t"], [1000 * v for v in ticks["vn_meas"]], label="measured (vn_meas)")
    ax.plot(ticks["t"], [1000 * v for v in ticks["delta_mps"]], "k--", label="delta")
    ax.set(xlabel="t (s)", ylabel="normal velocity (mm/s)", title=args.mcap.parent.name or str(args.mcap))
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print(f"{len(ticks['t'])} control ticks read; wrote {args.out}")
    return args.out


if __name__ == "__main__":
    main()
