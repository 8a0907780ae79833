#!/usr/bin/env python3
"""Converts the textured building geometry of a CityGML 2.0 file to CityGML 3.0.

    scripts/citygml2to3.py IN.gml OUT.gml

Kept, renamed after the CityGML 3.0 GML encoding (OGC 21-006r2, the schemas
of github.com/opengeospatial/CityGML-3.0Encodings):

- namespaces: core/bldg/app 2.0 -> http://www.opengis.net/citygml/3.0,
  .../building/3.0, .../appearance/3.0; gml -> http://www.opengis.net/gml/3.2;
  the thematic surfaces move to .../construction/3.0 (con:), ClosureSurface
  to core;
- bldg:boundedBy -> core:boundary, bldg:lod<N>MultiSurface / lod<N>Solid /
  lod<N>MultiCurve -> core:..., bldg:consistsOfBuildingPart ->
  bldg:buildingPart, app:appearanceMember -> core:appearanceMember,
  app:appearance -> core:appearance, app:surfaceDataMember -> app:surfaceData;
- gml:Solid/gml:exterior/gml:CompositeSurface -> gml:Shell (GML 3.2);
- app:target uri="#p" holding app:TexCoordList/app:textureCoordinates
  ring="#r" -> app:textureParameterization/app:TextureAssociation with
  app:target "#p" and an app:TexCoordList listing the app:textureCoordinates,
  then the app:ring of each, in the same order.

Dropped: attributes, addresses, generics, ADE content, openings (doors and
windows), lod4 geometry, bldg:lod0RoofEdge / lod0FootPrint (3.0 has no such
properties, and libcitygml does not read them from 2.0 either) and
app:TexCoordGen. Coordinates, ids and texture
URIs are copied as written, so a reader gives the same geometry and texture
coordinates for both files. Standard library only (xml.etree).
"""
import re
import sys
import xml.etree.ElementTree as ET

GML2 = "http://www.opengis.net/gml"
XLINK = "http://www.w3.org/1999/xlink"
CORE2 = "http://www.opengis.net/citygml/2.0"
BLDG2 = "http://www.opengis.net/citygml/building/2.0"
APP2 = "http://www.opengis.net/citygml/appearance/2.0"

GML = "http://www.opengis.net/gml/3.2"
CORE = "http://www.opengis.net/citygml/3.0"
BLDG = "http://www.opengis.net/citygml/building/3.0"
CON = "http://www.opengis.net/citygml/construction/3.0"
APP = "http://www.opengis.net/citygml/appearance/3.0"

PREFIXES = {"core": CORE, "bldg": BLDG, "con": CON, "app": APP, "gml": GML, "xlink": XLINK}

CON_SURFACES = {"WallSurface", "RoofSurface", "GroundSurface", "OuterCeilingSurface",
                "OuterFloorSurface", "FloorSurface", "InteriorWallSurface", "CeilingSurface"}


def split(tag):
    ns, _, local = tag[1:].partition("}")
    return ns, local


def q(ns, local):
    return "{%s}%s" % (ns, local)


def copy_attributes(src, dst):
    for k, v in src.attrib.items():
        if k == q(GML2, "id"):
            k = q(GML, "id")
        dst.set(k, v)


def convert_gml(e):
    """A GML 3.1 geometry element as GML 3.2."""
    ns, local = split(e.tag)
    out = ET.Element(q(GML, local))
    copy_attributes(e, out)
    out.text = e.text
    for c in e:
        if split(c.tag)[0] != GML2:
            continue
        if local == "exterior" and split(c.tag)[1] == "CompositeSurface":
            # The exterior of a GML 3.2 solid is a gml:Shell.
            shell = ET.SubElement(out, q(GML, "Shell"))
            copy_attributes(c, shell)
            for m in c:
                shell.append(convert_gml(m))
            continue
        out.append(convert_gml(c))
    return out


def convert_texture(e):
    out = ET.Element(q(APP, "ParameterizedTexture"))
    copy_attributes(e, out)
    is_front = e.find(q(APP2, "isFront"))
    if is_front is not None:  # AbstractSurfaceData's property comes first in 3.0
        ET.SubElement(out, q(APP, "isFront")).text = is_front.text
    for name in ("imageURI", "mimeType", "textureType", "wrapMode", "borderColor"):
        c = e.find(q(APP2, name))
        if c is not None:
            ET.SubElement(out, q(APP, name)).text = c.text
    for target in e.findall(q(APP2, "target")):
        lst = target.find(q(APP2, "TexCoordList"))
        if lst is None:
            continue  # TexCoordGen: not converted
        param = ET.SubElement(out, q(APP, "textureParameterization"))
        assoc = ET.SubElement(param, q(APP, "TextureAssociation"))
        ET.SubElement(assoc, q(APP, "target")).text = target.get("uri")
        inner = ET.SubElement(assoc, q(APP, "textureParameterization"))
        new_list = ET.SubElement(inner, q(APP, "TexCoordList"))
        coords = lst.findall(q(APP2, "textureCoordinates"))
        for c in coords:
            ET.SubElement(new_list, q(APP, "textureCoordinates")).text = c.text
        for c in coords:
            ET.SubElement(new_list, q(APP, "ring")).text = c.get("ring")
    return out


def convert_appearance(e):
    out = ET.Element(q(APP, "Appearance"))
    copy_attributes(e, out)
    theme = e.find(q(APP2, "theme"))
    if theme is not None:
        ET.SubElement(out, q(APP, "theme")).text = theme.text
    for member in e.findall(q(APP2, "surfaceDataMember")):
        data = ET.SubElement(out, q(APP, "surfaceData"))
        copy_attributes(member, data)
        tex = member.find(q(APP2, "ParameterizedTexture"))
        if tex is not None:
            data.append(convert_texture(tex))
    return out


def convert_object(e):
    """A building, building part or thematic surface; None when dropped."""
    ns, local = split(e.tag)
    if ns != BLDG2:
        return None
    if local in CON_SURFACES:
        out = ET.Element(q(CON, local))
    elif local == "ClosureSurface":
        out = ET.Element(q(CORE, local))
    elif local in ("Building", "BuildingPart"):
        out = ET.Element(q(BLDG, local))
    else:
        return None  # doors, windows, installations, rooms
    copy_attributes(e, out)
    for prop in e:
        pns, plocal = split(prop.tag)
        if pns == APP2 and plocal == "appearance":
            wrap = ET.SubElement(out, q(CORE, "appearance"))
            for a in prop.findall(q(APP2, "Appearance")):
                wrap.append(convert_appearance(a))
        elif pns == BLDG2 and plocal.startswith("lod") and plocal[3:4] in "0123":
            if plocal in ("lod0RoofEdge", "lod0FootPrint"):
                # 3.0 has neither (a roof edge became a RoofSurface's
                # lod0MultiSurface), and libcitygml skips both when it reads
                # the 2.0 file: dropped, so both files hold the same surfaces.
                continue
            wrap = ET.SubElement(out, q(CORE, plocal))
            copy_attributes(prop, wrap)
            for g in prop:
                if split(g.tag)[0] == GML2:
                    wrap.append(convert_gml(g))
        elif pns == BLDG2 and plocal in ("boundedBy", "consistsOfBuildingPart"):
            name = q(CORE, "boundary") if plocal == "boundedBy" else q(BLDG, "buildingPart")
            for child in prop:
                converted = convert_object(child)
                if converted is not None:
                    ET.SubElement(out, name).append(converted)
    return out


def convert(root):
    if root.tag != q(CORE2, "CityModel"):
        raise SystemExit("citygml2to3.py: the root is %s, not CityGML 2.0's core:CityModel" %
                         root.tag)
    out = ET.Element(q(CORE, "CityModel"))
    for c in root:
        ns, local = split(c.tag)
        if ns == GML2 and local == "boundedBy":
            out.append(convert_gml(c))
        elif ns == CORE2 and local == "cityObjectMember":
            for obj in c:
                converted = convert_object(obj)
                if converted is not None:
                    ET.SubElement(out, q(CORE, "cityObjectMember")).append(converted)
        elif ns == APP2 and local == "appearanceMember":
            for a in c.findall(q(APP2, "Appearance")):
                ET.SubElement(out, q(CORE, "appearanceMember")).append(convert_appearance(a))
    return out


def parse_lenient(path):
    """Parses the file; prefixes used but never declared (PLATEAU's `energy:`)
    are bound to placeholder namespaces first, which the conversion drops."""
    with open(path, encoding="utf-8") as f:
        text = f.read()
    declared = set(re.findall(r"xmlns:([A-Za-z_][\w.-]*)\s*=", text)) | {"xml", "xmlns"}
    used = set(re.findall(r"</?([A-Za-z_][\w.-]*):[A-Za-z_]", text))
    missing = sorted(used - declared)
    if missing:
        root = re.search(r"<[A-Za-z_][\w.-]*:CityModel\b", text)
        if root is None:
            raise SystemExit("citygml2to3.py: no CityModel start tag in " + path)
        decl = "".join(' xmlns:%s="urn:undeclared:%s"' % (p, p) for p in missing)
        text = text[:root.end()] + decl + text[root.end():]
    return ET.fromstring(text.encode("utf-8"))


def main():
    if len(sys.argv) != 3:
        raise SystemExit("usage: citygml2to3.py IN.gml OUT.gml")
    for prefix, uri in PREFIXES.items():
        ET.register_namespace(prefix, uri)
    root = convert(parse_lenient(sys.argv[1]))
    ET.indent(root, space=" ")
    ET.ElementTree(root).write(sys.argv[2], encoding="UTF-8", xml_declaration=True)


if __name__ == "__main__":
    main()
