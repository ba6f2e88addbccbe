"""Check that maturin's build of hc-py resolves every shared dependency with the features
`cargo test --workspace` gives it, so the Python build reuses the test build's artefacts
(a difference in one crate's features changes its hash and rebuilds it and everything
above it, burn included). Exits 1 and lists the differences; fix them with the feature
pins at the end of crates/hc-py/Cargo.toml.

    python3 crates/hc-py/scripts/check_feature_pins.py
"""

import subprocess
import sys


def features(*args):
    out = subprocess.run(
        ["cargo", "tree", "--prefix", "none", "-f", "{p}|{f}", *args],
        check=True, capture_output=True, text=True,
    ).stdout
    found = {}
    for line in out.splitlines():
        if "|" not in line:
            continue
        package, feats = line.replace(" (*)", "").split("|", 1)
        package = package.replace(" (proc-macro)", "").strip()
        found.setdefault(package, set()).add(feats.strip())
    return found


def main():
    workspace = features("--workspace", "-e", "normal,build,dev")
    python = features("-p", "hc-py", "-e", "normal,build")
    bad = [
        f"{p}: cargo test --workspace {sorted(workspace[p])}, hc-py {sorted(f)}"
        for p, f in sorted(python.items())
        if p in workspace and workspace[p] != f
    ]
    if bad:
        print("hc-py resolves these dependencies with other features than the test build:")
        print("\n".join(bad))
        sys.exit(1)
    print(f"hc-py: {len(python)} dependencies resolved as in cargo test --workspace")


if __name__ == "__main__":
    main()
