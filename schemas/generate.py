"""Regenerate generatedSchema.usda and plugInfo.json from schema.usda.

Needs jinja2 (for pxr's usdGenSchema); only developers who change the schema run it:
    python schemas/generate.py
The plugin is codeless, so the placeholders usdGenSchema leaves for a compiled library
are replaced with the folder itself. (The TfType names carry the library prefix twice,
'UsdrigUsdrigWidgetAPI'; only the schema identifiers, 'UsdrigWidgetAPI', appear in USD files.)
"""
import json
import pathlib
import re
import subprocess
import sys

HERE = pathlib.Path(__file__).resolve().parent


def main() -> None:
    subprocess.run([sys.executable, "-m", "pxr.Usd.usdGenSchema", "schema.usda", "."],
                   cwd=HERE, check=True)
    info_path = HERE / "plugInfo.json"
    text = info_path.read_text()
    body = json.loads(re.sub(r"^#.*$", "", text, flags=re.M))
    plugin = body["Plugins"][0]
    plugin["LibraryPath"] = ""
    plugin["ResourcePath"] = "."
    plugin["Root"] = "."
    info_path.write_text(json.dumps(body, indent=4, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
