<?xml version="1.0" encoding="UTF-8"?>
<core:CityModel xmlns:core="http://www.opengis.net/citygml/2.0" xmlns:bldg="http://www.opengis.net/citygml/building/2.0" xmlns:app="http://www.opengis.net/citygml/appearance/2.0" xmlns:gml="http://www.opengis.net/gml" xmlns:xlink="http://www.w3.org/1999/xlink">
	<gml:boundedBy>
		<gml:Envelope srsName="http://www.opengis.net/def/crs/EPSG/0/6697" srsDimension="3">
			<gml:lowerCorner>35.5410 139.7764 9.66</gml:lowerCorner>
			<gml:upperCorner>35.5412 139.7765 12.45</gml:upperCorner>
		</gml:Envelope>
	</gml:boundedBy>
	<core:cityObjectMember>
		<bldg:Building gml:id="BLD_0772bfd9">
			<bldg:boundedBy>
				<bldg:WallSurface gml:id="wall_HNAP0876_p2401_3">
					<bldg:lod2MultiSurface>
						<gml:MultiSurface>
							<gml:surfaceMember>
								<gml:Polygon gml:id="poly_HNAP0876_p2401_3">
									<gml:exterior>
										<gml:LinearRing gml:id="line_HNAP0876_p2401_3">
											<gml:posList>35.541104027700676 139.77644170106305 9.67038761 35.54105402717062 139.77647711287366 9.66959317 35.5410540264314 139.77647711885106 12.44459312 35.54110402693967 139.77644170705582 12.44538756 35.541104027700676 139.77644170106305 9.67038761</gml:posList>
										</gml:LinearRing>
									</gml:exterior>
								</gml:Polygon>
							</gml:surfaceMember>
						</gml:MultiSurface>
					</bldg:lod2MultiSurface>
				</bldg:WallSurface>
			</bldg:boundedBy>
			<bldg:boundedBy>
				<bldg:RoofSurface gml:id="roof_1">
					<bldg:lod2MultiSurface>
						<gml:MultiSurface>
							<gml:surfaceMember>
								<gml:Polygon>
									<gml:exterior>
										<gml:LinearRing>
											<gml:pos>35.5411 139.7764 12.44</gml:pos>
											<gml:pos>35.5410 139.7765 12.44</gml:pos>
											<gml:pos>35.5410 139.7764 12.45</gml:pos>
											<gml:pos>35.5411 139.7764 12.44</gml:pos>
										</gml:LinearRing>
									</gml:exterior>
								</gml:Polygon>
							</gml:surfaceMember>
						</gml:MultiSurface>
					</bldg:lod2MultiSurface>
				</bldg:RoofSurface>
			</bldg:boundedBy>
		</bldg:Building>
	</core:cityObjectMember>
	<app:appearanceMember>
		<app:Appearance>
			<app:theme>rgbTexture</app:theme>
			<app:surfaceDataMember>
				<app:ParameterizedTexture>
					<app:imageURI>53392642_bldg_6697_appearance/hnap0876.jpg</app:imageURI>
					<app:mimeType>image/jpg</app:mimeType>
					<app:target uri="#poly_HNAP0876_p2401_3">
						<app:TexCoordList>
							<app:textureCoordinates ring="#line_HNAP0876_p2401_3">0.7576057 0.6513783 0.7576057 0.6901396 0.7476923 0.6901396 0.7476923 0.6513783 0.7576057 0.6513783</app:textureCoordinates>
						</app:TexCoordList>
					</app:target>
				</app:ParameterizedTexture>
			</app:surfaceDataMember>
		</app:Appearance>
	</app:appearanceMember>
</core:CityModel>
