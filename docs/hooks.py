"""mkdocs hook: an env card per built-in scenario (envs/<name>.md), made at build time by
``marl_highway.cards`` from the scenario files, so the cards never drift from the envs; the
index ends with the env module's docstring (the default scenario's card)."""

from mkdocs.structure.files import File

import scenarios
from marl_highway.cards import env_card, module_doc


def on_files(files, config):
    rows = []
    for name in scenarios.names():
        files.append(File.generated(config, f"envs/{name}.md", content=env_card(name)))
        sc = scenarios.load(name)
        rows.append(f"| [{name}]({name}.md) | {sc.n_vehicles} | {sc.road.lanes} | {sc.description} |")
    index = ("# Environments\n\nEvery built-in scenario, each an env card made from its scenario file.\n\n"
             "| scenario | vehicles | lanes | what |\n|---|---|---|---|\n" + "\n".join(rows) + "\n"
             + module_doc().replace("\n# ", "\n## ", 1))  # the env module's docstring: the default's card
    files.append(File.generated(config, "envs/index.md", content=index))
    return files
