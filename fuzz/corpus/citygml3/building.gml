<?xml version="1.0" encoding="UTF-8"?>
<!-- A CityGML 3.0 building written after the schemas of OGC 21-006r2
     (github.com/opengeospatial/CityGML-3.0Encodings, Schema/): thematic
     surfaces of the construction module below core:boundary, a building
     part, a solid referencing boundary polygons by xlink, a CityModel-level
     appearance and a local one with a back-side texture. Used by
     citygml3_reader_test.cc; the texture images are written by the test. -->
<core:CityModel xmlns:core="http://www.opengis.net/citygml/3.0"
    xmlns:bldg="http://www.opengis.net/citygml/building/3.0"
    xmlns:con="http://www.opengis.net/citygml/construction/3.0"
    xmlns:app="http://www.opengis.net/citygml/appearance/3.0"
    xmlns:gen="http://www.opengis.net/citygml/generics/3.0"
    xmlns:gml="http://www.opengis.net/gml/3.2"
    xmlns:xlink="http://www.w3.org/1999/xlink">
  <gml:boundedBy>
    <gml:Envelope srsName="EPSG:25832" srsDimension="3">
      <gml:lowerCorner>690000 5336000 500</gml:lowerCorner>
      <gml:upperCorner>690010 5336006 508</gml:upperCorner>
    </gml:Envelope>
  </gml:boundedBy>
  <core:cityObjectMember>
    <bldg:Building gml:id="B1">
      <gml:name>test building</gml:name>
      <core:genericAttribute>
        <gen:StringAttribute><gen:name>note</gen:name><gen:value>x</gen:value></gen:StringAttribute>
      </core:genericAttribute>
      <core:boundary>
        <con:WallSurface gml:id="W1">
          <core:lod2MultiSurface>
            <gml:MultiSurface>
              <gml:surfaceMember>
                <gml:Polygon gml:id="W1_poly">
                  <gml:exterior>
                    <gml:LinearRing gml:id="W1_ring">
                      <gml:posList srsDimension="3">690000 5336000 500 690010 5336000 500 690010 5336000 506 690000 5336000 506 690000 5336000 500</gml:posList>
                    </gml:LinearRing>
                  </gml:exterior>
                  <gml:interior>
                    <gml:LinearRing gml:id="W1_hole">
                      <gml:posList>690004 5336000 502 690004 5336000 504 690006 5336000 504 690006 5336000 502 690004 5336000 502</gml:posList>
                    </gml:LinearRing>
                  </gml:interior>
                </gml:Polygon>
              </gml:surfaceMember>
            </gml:MultiSurface>
          </core:lod2MultiSurface>
        </con:WallSurface>
      </core:boundary>
      <core:boundary>
        <con:RoofSurface gml:id="R1">
          <core:lod2MultiSurface>
            <gml:MultiSurface>
              <gml:surfaceMember>
                <gml:Polygon gml:id="R1_poly">
                  <gml:exterior>
                    <gml:LinearRing gml:id="R1_ring">
                      <gml:pos>690000 5336000 506</gml:pos>
                      <gml:pos>690010 5336000 506</gml:pos>
                      <gml:pos>690010 5336006 508</gml:pos>
                      <gml:pos>690000 5336006 508</gml:pos>
                      <gml:pos>690000 5336000 506</gml:pos>
                    </gml:LinearRing>
                  </gml:exterior>
                </gml:Polygon>
              </gml:surfaceMember>
            </gml:MultiSurface>
          </core:lod2MultiSurface>
        </con:RoofSurface>
      </core:boundary>
      <core:boundary>
        <con:GroundSurface gml:id="G1">
          <core:lod2MultiSurface>
            <gml:MultiSurface>
              <gml:surfaceMember>
                <gml:Polygon>
                  <gml:exterior>
                    <gml:LinearRing>
                      <gml:posList>690000 5336000 500 690000 5336006 500 690010 5336006 500 690010 5336000 500 690000 5336000 500</gml:posList>
                    </gml:LinearRing>
                  </gml:exterior>
                </gml:Polygon>
              </gml:surfaceMember>
            </gml:MultiSurface>
          </core:lod2MultiSurface>
        </con:GroundSurface>
      </core:boundary>
      <core:lod2Solid>
        <gml:Solid>
          <gml:exterior>
            <gml:Shell>
              <gml:surfaceMember xlink:href="#W1_poly"/>
              <gml:surfaceMember xlink:href="#R1_poly"/>
              <gml:surfaceMember>
                <gml:Polygon gml:id="S1_poly">
                  <gml:exterior>
                    <gml:LinearRing>
                      <gml:posList>690010 5336000 500 690010 5336006 500 690010 5336006 508 690010 5336000 506 690010 5336000 500</gml:posList>
                    </gml:LinearRing>
                  </gml:exterior>
                </gml:Polygon>
              </gml:surfaceMember>
            </gml:Shell>
          </gml:exterior>
        </gml:Solid>
      </core:lod2Solid>
      <bldg:buildingPart>
        <bldg:BuildingPart gml:id="BP1">
          <core:boundary>
            <con:WallSurface gml:id="W2">
              <core:lod2MultiSurface>
                <gml:MultiSurface>
                  <gml:surfaceMember>
                    <gml:Polygon gml:id="W2_poly">
                      <gml:exterior>
                        <gml:LinearRing gml:id="W2_ring">
                          <gml:posList>690000 5336006 500 690000 5336000 500 690000 5336000 506 690000 5336006 508 690000 5336006 500</gml:posList>
                        </gml:LinearRing>
                      </gml:exterior>
                    </gml:Polygon>
                  </gml:surfaceMember>
                </gml:MultiSurface>
              </core:lod2MultiSurface>
            </con:WallSurface>
          </core:boundary>
        </bldg:BuildingPart>
      </bldg:buildingPart>
      <core:appearance>
        <app:Appearance>
          <app:theme>infrared</app:theme>
          <app:surfaceData>
            <app:ParameterizedTexture gml:id="T_back">
              <app:isFront>false</app:isFront>
              <app:imageURI>tex/back.png</app:imageURI>
              <app:textureParameterization>
                <app:TextureAssociation>
                  <app:target>#W2_poly</app:target>
                  <app:textureParameterization>
                    <app:TexCoordList>
                      <app:textureCoordinates>0 0 1 0 1 0.75 0 1 0 0</app:textureCoordinates>
                      <app:ring>#W2_ring</app:ring>
                    </app:TexCoordList>
                  </app:textureParameterization>
                </app:TextureAssociation>
              </app:textureParameterization>
            </app:ParameterizedTexture>
          </app:surfaceData>
        </app:Appearance>
      </core:appearance>
    </bldg:Building>
  </core:cityObjectMember>
  <core:appearanceMember>
    <app:Appearance>
      <app:theme>rgbTexture</app:theme>
      <app:surfaceData>
        <app:ParameterizedTexture gml:id="T_wall">
          <app:imageURI>tex/wall.png</app:imageURI>
          <app:mimeType>image/png</app:mimeType>
          <app:textureParameterization>
            <app:TextureAssociation>
              <app:target>#W1_poly</app:target>
              <app:textureParameterization>
                <app:TexCoordList>
                  <app:textureCoordinates>0 0 1 0 1 1 0 1 0 0</app:textureCoordinates>
                  <app:textureCoordinates>0.4 0.3333333 0.4 0.6666667 0.6 0.6666667 0.6 0.3333333 0.4 0.3333333</app:textureCoordinates>
                  <app:ring>#W1_ring</app:ring>
                  <app:ring>#W1_hole</app:ring>
                </app:TexCoordList>
              </app:textureParameterization>
            </app:TextureAssociation>
          </app:textureParameterization>
          <app:textureParameterization>
            <app:TextureAssociation>
              <app:target>#W2_poly</app:target>
              <app:textureParameterization>
                <app:TexCoordList>
                  <app:textureCoordinates>0 0 0.5 0 0.5 0.5 0 0.6 0 0</app:textureCoordinates>
                  <app:ring>#W2_ring</app:ring>
                </app:TexCoordList>
              </app:textureParameterization>
            </app:TextureAssociation>
          </app:textureParameterization>
        </app:ParameterizedTexture>
      </app:surfaceData>
      <app:surfaceData xlink:href="#T_roof"/>
    </app:Appearance>
  </core:appearanceMember>
  <core:appearanceMember>
    <app:Appearance>
      <app:theme>roofOnly</app:theme>
      <app:surfaceData>
        <app:ParameterizedTexture gml:id="T_roof">
          <app:imageURI>tex/roof.png</app:imageURI>
          <app:textureParameterization>
            <app:TextureAssociation>
              <app:target>#R1_poly</app:target>
              <app:textureParameterization>
                <app:TexCoordList>
                  <app:textureCoordinates>0 0 1 0 1 1 0 1 0 0</app:textureCoordinates>
                  <app:ring>#R1_ring</app:ring>
                </app:TexCoordList>
              </app:textureParameterization>
            </app:TextureAssociation>
          </app:textureParameterization>
        </app:ParameterizedTexture>
      </app:surfaceData>
    </app:Appearance>
  </core:appearanceMember>
</core:CityModel>
