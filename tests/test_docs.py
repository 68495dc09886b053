"""The documentation agrees with the code: cited sections exist, named modules import, the
environment card matches the configuration. (The site itself is built by `make test` with
`mkdocs build --strict`, not here.)"""

from __future__ import annotations

import importlib
import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
SRC = ROOT / "src" / "auv3d"
SPEC = ROOT.parent / "shared" / "spec" / "MODEL.md"

MODULE_RE = re.compile(r"\bauv3d(?:\.[A-Za-z_][A-Za-z0-9_]*)+")
REPO_PATH_RE = r"`((?:src|tests|docs|scenarios|experiments|benchmarks|agents)/[\w./-]*)`"
MOVED_RE = re.compile(r"<!-- moved:start.*?-->(.*?)<!-- moved:end -->", re.S)


def spec_citations(text: str) -> set[str]:
    """Section numbers cited as "§N" / "§N.M", except Fossen's own sections ("Fossen 2011
    §6.4" cites the book, not the model page)."""
    cited = set()
    for m in re.finditer(r"§\s*(\d+(?:\.\d+)?)", text):
        if "Fossen" in text[max(0, m.start() - 16) : m.start()]:
            continue
        cited.add(m.group(1))
    return cited


def model_sections() -> list[str]:
    text = (DOCS / "model.md").read_text(encoding="utf-8")
    headings = re.findall(r"^#{2,6} §(\d+(?:\.\d+)*) .*?(?:\{#(\S+)\})?$", text, re.M)
    for number, anchor in headings:  # a fixed anchor per section: model.md#s10.3
        assert anchor == f"s{number}", f"§{number} needs the anchor {{#s{number}}}"
    return [number for number, _ in headings]


def resolve(name: str) -> bool:
    """Whether `name` is an importable module, or an attribute reachable from one."""
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ModuleNotFoundError:
            continue
        for attr in parts[k:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


def doc_texts() -> dict[str, str]:
    pages = {p.relative_to(ROOT).as_posix(): p.read_text(encoding="utf-8")
             for p in sorted(DOCS.rglob("*.md"))}  # fmt: skip
    pages["README.md"] = (ROOT / "README.md").read_text(encoding="utf-8")
    return pages


# --------------------------------------------------------------------------------------------
# §N citations in the code land on a section of docs/model.md
# --------------------------------------------------------------------------------------------


def test_spec_citations_helper_sees_sections_and_skips_fossen():
    text = "spec §4; spec §1-§7; (spec §10.3: roll); Fossen (2011) §6.4; (Fossen 2011 §8.3)"
    assert spec_citations(text) == {"4", "1", "7", "10.3"}


def test_every_section_cited_in_src_is_a_heading_of_model_md():
    cited = set()
    for path in sorted(SRC.rglob("*")):
        if path.suffix in (".py", ".toml"):
            cited |= spec_citations(path.read_text(encoding="utf-8"))
    assert len(cited) >= 10, cited  # the code cites the model throughout
    missing = sorted(cited - set(model_sections()), key=lambda s: [int(x) for x in s.split(".")])
    assert not missing, f"cited in src/ but not a heading of docs/model.md: §{', §'.join(missing)}"


def test_model_md_is_numbered_like_the_spec():
    ours = model_sections()
    top = [s for s in ours if "." not in s]
    assert top == [str(i) for i in range(1, 11)]
    defects = [s for s in ours if s.startswith("10.")]
    if SPEC.exists():  # the spec lies beside the repository (shared/), not in it
        spec = SPEC.read_text(encoding="utf-8")
        assert top == re.findall(r"^## (\d+)\. ", spec, re.M)
        tail = spec.split("## 10.", 1)[1]
        n_defects = len(re.findall(r"^(\d+)\. ", tail, re.M))
        assert defects == [f"10.{i}" for i in range(1, n_defects + 1)]
    else:
        assert defects == [f"10.{i}" for i in range(1, 9)]


# --------------------------------------------------------------------------------------------
# Module paths in README.md and docs/ exist
# --------------------------------------------------------------------------------------------


def test_resolve_tells_real_names_from_moved_ones():
    assert resolve("auv3d.vehicle.dynamics.rk4_step")
    assert resolve("auv3d.make_vec")
    assert not resolve("auv3d.dynamics")  # a flat module of before the layers
    assert not resolve("auv3d.envs.reward.NO_SUCH_NAME")


def test_every_auv3d_name_in_readme_and_docs_resolves():
    bad = []
    for page, text in doc_texts().items():
        text = MOVED_RE.sub("", text)  # the release note names the old paths on purpose
        for name in sorted(set(MODULE_RE.findall(text))):
            if not resolve(name):
                bad.append(f"{page}: {name}")
    assert not bad, "names that do not import: " + "; ".join(bad)


def test_release_note_old_paths_are_gone_and_new_ones_import():
    text = (DOCS / "architecture.md").read_text(encoding="utf-8")
    block = MOVED_RE.search(text)
    assert block, "architecture.md lost its moved:start/moved:end markers"
    rows = re.findall(r"^\| `(auv3d\.\w+)` \| (.+) \|$", block.group(1), re.M)
    assert len(rows) >= 26  # every flat module of commit e6f19a5's parent
    for old, new in rows:
        spec = importlib.util.find_spec(old)
        # gone, or the name is now a layer package (auv3d.vehicle)
        assert spec is None or spec.submodule_search_locations is not None, old
        targets = MODULE_RE.findall(new)
        assert targets and all(resolve(t) for t in targets), (old, new)


def test_every_module_has_an_api_page_entry():
    entries = set()
    for page in (DOCS / "api").glob("*.md"):
        entries |= set(re.findall(r"^::: (auv3d[\w.]*)", page.read_text(encoding="utf-8"), re.M))
    modules = {
        "auv3d." + ".".join(p.relative_to(SRC).with_suffix("").parts)
        for p in SRC.rglob("*.py")
        if not p.stem.startswith("_")  # __init__, __main__ and private modules
    }
    missing = sorted(modules - entries)
    assert not missing, f"public modules without a '::: name' line in docs/api/: {missing}"


def test_every_page_is_in_the_nav():
    nav = set(re.findall(r":\s*(\S+\.md)\s*$", (ROOT / "mkdocs.yml").read_text(), re.M))
    pages = {p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")}
    assert pages == nav


# --------------------------------------------------------------------------------------------
# The environment card matches the configuration
# --------------------------------------------------------------------------------------------


def _section(text: str, heading: str) -> str:
    return text.split(f"\n## {heading}\n", 1)[1].split("\n## ", 1)[0]


def test_environment_card_observation_table_matches_obs_names():
    from auv3d.envs.config import default_env_config
    from auv3d.envs.observation import obs_names

    card = _section((DOCS / "environments.md").read_text(encoding="utf-8"), "Observation")
    rows = re.findall(r"^\| (\d+) \| `(\w+)` \|", card, re.M)
    v0, v1 = obs_names(default_env_config("v0")), obs_names(default_env_config("v1"))
    assert [name for _, name in rows] == [n for n in v1 if not n.startswith("sonar_")]
    for index, name in rows:
        assert v1[int(index)] == name
    sonar = [n for n in v0 if n.startswith("sonar_")]
    assert f"`{sonar[0]}` … `{sonar[-1]}`" in card
    assert "(78,)" in card and f"({len(v1)},)" in card and len(v0) == 78


def test_environment_card_reward_terms_match_the_code():
    from auv3d.envs.reward import REWARD_TERMS

    card = _section((DOCS / "environments.md").read_text(encoding="utf-8"), "Reward")
    assert tuple(re.findall(r"^\| `(\w+)` \|", card, re.M)) == REWARD_TERMS


def test_repository_paths_named_in_readme_and_docs_exist():
    bad = []
    for page, text in doc_texts().items():
        for path in re.findall(REPO_PATH_RE, text):
            if not (ROOT / path).exists():
                bad.append(f"{page}: {path}")
        if page == "README.md":  # links into docs/ (mkdocs checks the links between pages)
            bad += [f"README.md: {t}" for t in re.findall(r"\]\((docs/[\w/.-]+)\)", text)
                    if not (ROOT / t).exists()]  # fmt: skip
    assert not bad, "paths that do not exist: " + "; ".join(bad)
