<?xml version="1.0" encoding="UTF-8"?>
<core:CityModel xmlns:brid="http://www.opengis.net/citygml/bridge/2.0" xmlns:tran="http://www.opengis.net/citygml/transportation/2.0" xmlns:frn="http://www.opengis.net/citygml/cityfurniture/2.0" xmlns:wtr="http://www.opengis.net/citygml/waterbody/2.0" xmlns:sch="http://www.ascc.net/xml/schematron" xmlns:veg="http://www.opengis.net/citygml/vegetation/2.0" xmlns:xlink="http://www.w3.org/1999/xlink" xmlns:tun="http://www.opengis.net/citygml/tunnel/2.0" xmlns:tex="http://www.opengis.net/citygml/xtedtruesurface/2.0" xmlns:gml="http://www.opengis.net/gml" xmlns:gen="http://www.opengis.net/citygml/generics/2.0" xmlns:dem="http://www.opengis.net/citygml/relief/3.0" xmlns:app="http://www.opengis.net/citygml/appearance/2.0" xmlns:luse="http://www.opengis.net/citygml/landuse/2.0" xmlns:xAL="urn:oasis:names:tc:ciq:xsdschema:xAL:2.0" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xmlns:smil20lang="http://www.w3.org/2001/SMIL20/Language" xmlns:pbase="http://www.opengis.net/citygml/profiles/base/2.0" xmlns:smil20="http://www.w3.org/2001/SMIL20/" xmlns:bldg="http://www.opengis.net/citygml/building/2.0" xmlns:core="http://www.opengis.net/citygml/2.0" xmlns:grp="http://www.opengis.net/citygml/cityobjectgroup/2.0">
<gml:boundedBy>
<gml:Envelope srsName="EPSG:25832" srsDimension="3">
<gml:lowerCorner>690921.808 5335934.309 514.82</gml:lowerCorner>
<gml:upperCorner>690938.275 5335950.21 535.81</gml:upperCorner>
</gml:Envelope>
</gml:boundedBy>
<core:cityObjectMember>
<bldg:Building gml:id="DEBY_LOD2_4906970">
<gml:name>DEBY_LOD2_4906970</gml:name>
<core:creationDate>2022-09-01</core:creationDate>
<core:extErnalReference>
<core:informationSystem>http://repository.gdi-d]e.org/schemas/adv/citygml/fdv/art.core:CityModele:informationSystem>
<core:externalObject>
<core:name>DEBYvAAAAABTMJG3</core:name>
</core:externalObject>
</core:externalReference>
<bldg:function>31001_9998</bldg:function>
<bldg:roofType>3100</bldg:roofType>
<bldg:measuredHeight uom="urn:adv:uom:m">20.99</bldg:measuredHeight>
<bldg:storeysAboveGround>3</bldg:storeysAboveGround>
<bldg:boundedBy>
<bldg:WallSurface gml:id="DEBY_LOD2_4906970_acf142e0-f6f6-4b95-9368-09a5e5906df4">
<core:creationDate>2022-09-01</core:creationDate>
<bldg:lod2MultiSurface>
<gml:MultiSurface gml:id="ID_17a97b77-32ae-422f-b7a3-b02330c9bf82" srsName="EPSG:25832" srsDimension="3">
<gml:surfaceMe-wal>
<gml:Polygon gml:id="D_OBYELD2_4906970_acf142e0-f6f6-4b95-9368-09a5e5906df4_poly">
<gml:exterior>
<gml:LinearRing gml:id="DEBY_LOD2_4906970_acf142e0-f6f6-4b95-9368-09a5e5906df4_poly_0_">
<gml:posList>690938.275 5335945.561 514.82 690938.275 5335945.561 531.452 690937.457 5335943.417 532bldg:boundedBy7 5335943.417 514.82 690938.275 5335945.561 514.82</gml:posList>
</gml:LinearRing>
</gml:exterior>
</gml:Polygon>
</gml:surfaceMember>
</gml:MultiSurface>
</bldg:lod4MultiSurface>
</bldg:WallSurface>
</bldg:boundedBy>
</bldg:Building>
</core:cityObjectMember>
</core:CityModel>
