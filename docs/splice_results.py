"""Copy selected sections of results/README.md (made by `make tables`) verbatim into README.md's Results.

Usage (repo root, after `make benchmark && make tables`): python docs/splice_results.py
"""
from pathlib import Path

res = Path("results/README.md").read_text()
default = res[res.index("\n## default\n"):]
default = default[:default.index("\n## ", 5)] if "\n## " in default[5:] else default

def section(title, stop_prefix):
    i = default.index(title)
    j = default.find(stop_prefix, i + len(title))
    return default[i + len(title):j].strip()

wall = section("#### Wall time per track (s)\n", "\n#")
targets = section("##### Targets at 240×320\n", "\n#")
flat = section("##### flat\n", "\n#####")
flat = flat[:flat.index("\n\nThesis Table 1")] + "\n\n" + flat[flat.index("Thesis Table 1"):]
mat_intro = section("#### Materials (thesis Table 1)\n", "\n#####")
steps = section("### loss_estimators\n", "\nL_R / L_DR with n renders")
body = f"""From `results/README.md` of one default run on 2 CPU cores shared with other work (the full file
also has the render, loss-estimator and stability tables, the plots and every setting):

**Wall time per track (s)**

{wall}

**Geometry: targets at 240×320** (∇PointFusion and ICP against gradslam 0.1.0, same run)

{targets}

**Loss cost per training step** (issue #4's targets: L_IR ≤ 0.2×, L_DR ≤ 1× L_R with 9 renders).
L_R is autograd through the renderer, as the published L_R code; `L_DR` is timed as used (closed-form
per-pixel gradients, `method.material.disentangled`), `L_DR autograd` the like-for-like row.
{steps}

**Materials, flat network (the thesis's Table 1).** {mat_intro}

{flat}
"""
readme = Path("README.md").read_text()
start = readme.index("## Results\n") + len("## Results\n")
end = readme.index("\n## What is where")
intro = """
The published table is `results/README.md`, rendered by `make tables` from the CSVs of every
`results/<dataset>/` (`python -m bench tables results`); no number in it is typed by hand, and the
excerpt below is copied from it. [docs/benchmark.md](docs/benchmark.md) explains every track and how
to read error against run time.

"""
Path("README.md").write_text(readme[:start] + intro + body + "\n" + readme[end:])
print("ok")
