"""Science Birds level files load as the game reads them (objects, counts, positions), and bad files are refused."""

import re

import pytest

from icprl_envs_angrybirds.levels import LevelError, load_science_birds_file, parse_science_birds_xml
from icprl_envs_angrybirds.physics import World

DECLARED = {  # the reference README's table
    "level-1": (1, ("BirdRed", "BirdRed", "BirdBlue"), (-5, -2.5), {"Block": 2, "Pig": 1, "TNT": 1, "Platform": 0}),
    "level-2": (2, ("BirdBlue", "BirdBlack", "BirdYellow", "BirdRed"), (-9, -2.5),
                {"Block": 0, "Pig": 1, "TNT": 0, "Platform": 1}),
    "level-3": (1, ("BirdWhite", "BirdBlue", "BirdYellow", "BirdRed"), (-5, -2.5),
                {"Block": 12, "Pig": 12, "TNT": 0, "Platform": 0}),
    "level-4": (2, ("BirdBlack", "BirdRed", "BirdBlack", "BirdRed"), (-7, -2.5),
                {"Block": 14, "Pig": 3, "TNT": 0, "Platform": 0}),
}
_ELEMENT = re.compile(r"<(Block|Pig|TNT|Platform)\s([^>]*)>")
_ATTR = re.compile(r'(\w+)="([^"]*)"')


def test_reference_files_are_not_well_formed_xml(reference_levels):
    import xml.etree.ElementTree as ET
    for path in reference_levels:
        with pytest.raises(ET.ParseError):
            ET.fromstring(path.read_bytes())


def test_reference_levels_load_with_what_they_declare(reference_levels):
    for path in reference_levels:
        level = load_science_birds_file(path)
        width, birds, slingshot, counts = DECLARED[path.stem]
        assert (level.width, level.birds, level.slingshot) == (width, birds, slingshot)
        assert {k: level.count(k) for k in counts} == counts
        declared = [dict(_ATTR.findall(m.group(2)), kind=m.group(1)) for m in _ELEMENT.finditer(path.read_text())]
        assert len(declared) == len(level.objects)
        for obj, raw in zip(level.objects, declared):
            assert obj.kind == raw["kind"]
            assert (obj.x, obj.y) == (float(raw["x"]), float(raw["y"]))
            assert obj.rotation == float(raw.get("rotation", 0))
            if obj.kind == "Block":
                assert (obj.type, obj.material) == (raw["type"], raw["material"])
            if obj.kind == "Platform":
                assert (obj.scale_x, obj.scale_y) == (float(raw["scaleX"]), float(raw["scaleY"]))


def test_reference_levels_build_and_run(reference_levels):
    for path in reference_levels:
        level = load_science_birds_file(path)
        world = World(level)
        kinds = {"Block": "block", "Pig": "pig", "TNT": "tnt", "Platform": "platform"}
        for obj, thing in zip(level.objects, world.things.values()):
            assert thing.kind == kinds[obj.kind]
            assert (thing.body.position.x, thing.body.position.y) == pytest.approx((obj.x, obj.y))
        assert world.pigs_total == level.count("Pig")
        for _ in level.birds:
            report = world.shoot(35, 0.9)
            assert report.steps > 0 and report.events
        assert not world.birds_left


def test_clean_xml_reads_the_same(reference_levels):
    text = reference_levels[0].read_text()
    clean = text.replace('encoding="utf-16"', 'encoding="utf-8"')
    clean = re.sub(r'(<Camera [^>]*?)\s*>', r'\1 />', clean)
    clean = re.sub(r'(<Slingshot [^>]*?)\s*>', r'\1 />', clean)
    import xml.etree.ElementTree as ET
    ET.fromstring(clean.encode())  # well-formed now
    assert parse_science_birds_xml(clean, "level-1") == load_science_birds_file(reference_levels[0])


BASE = '<Level><Camera x="0" y="0" minWidth="15" maxWidth="17.5"><Birds><Bird type="BirdRed"/></Birds>' \
       '<Slingshot x="-5" y="-2.5"><GameObjects>{}</GameObjects></Level>'


@pytest.mark.parametrize("objects, message", [
    ('<Block type="RectFat" x="1" y="1"/>', "needs a material"),
    ('<Block type="RectFat" material="Wood" x="1" y="1"/>', "material"),
    ('<Block type="Cube" material="wood" x="1" y="1"/>', "unknown block type"),
    ('<Pig type="KingPig" x="1" y="1"/>', "unknown pig type"),
    ('<Pig type="BasicSmall" x="one" y="1"/>', "not a number"),
    ('<Pig type="BasicSmall" y="1"/>', "missing required attribute 'x'"),
    ('<Pig type="BasicSmall" x="1e9" y="1"/>', "less than or equal"),
    ('<Pig type="BasicSmall" x="nan" y="1"/>', "finite"),
    ('<Spring x="1" y="1"/>', "unknown element <Spring>"),
])
def test_bad_levels_are_refused(objects, message):
    with pytest.raises(LevelError, match=message):
        parse_science_birds_xml(BASE.format(objects), "bad")


def test_missing_parts_and_huge_files_are_refused():
    with pytest.raises(LevelError, match="Slingshot"):
        parse_science_birds_xml(BASE.replace('<Slingshot x="-5" y="-2.5">', ""), "bad")
    with pytest.raises(LevelError, match="Camera"):
        parse_science_birds_xml(BASE.replace('<Camera x="0" y="0" minWidth="15" maxWidth="17.5">', ""), "bad")
    with pytest.raises(LevelError, match="unknown bird"):
        parse_science_birds_xml(BASE.replace("BirdRed", "BirdOrange").format(""), "bad")
    with pytest.raises(LevelError, match="too large"):
        parse_science_birds_xml(BASE.format("<!--" + "x" * 2_000_000 + "-->"), "big")
