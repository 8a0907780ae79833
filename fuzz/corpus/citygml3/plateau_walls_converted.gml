<?xml version='1.0' encoding='UTF-8'?>
<core:CityModel xmlns:app="http://www.opengis.net/citygml/appearance/3.0" xmlns:bldg="http://www.opengis.net/citygml/building/3.0" xmlns:con="http://www.opengis.net/citygml/construction/3.0" xmlns:core="http://www.opengis.net/citygml/3.0" xmlns:gml="http://www.opengis.net/gml/3.2" xmlns:xlink="http://www.w3.org/1999/xlink">
 <gml:boundedBy>
  <gml:Envelope srsName="http://www.opengis.net/def/crs/EPSG/0/6697" srsDimension="3">
   <gml:lowerCorner>35.538213152192796 139.77492484044808 2.466</gml:lowerCorner>
   <gml:upperCorner>35.54192121842839 139.77926068928994 19.66144493</gml:upperCorner>
  </gml:Envelope>
 </gml:boundedBy>
 <core:cityObjectMember>
<bldg:Building gml:id="BLD_0772bfd9-fa36-4747-ad0f-1e57f883f745">
<core:boundary>
    <con:WallSurface gml:id="wall_HNAP0034_p2438_1">
     <core:lod2MultiSurface>
      <gml:MultiSurface>
       <gml:surfaceMember>
        <gml:Polygon gml:id="poly_HNAP0034_p2438_1">
         <gml:exterior>
          <gml:LinearRing gml:id="line_HNAP0034_p2438_1">
           <gml:posList>35.53859090482195 139.77753617826951 3.29335295 35.538590905013415 139.77753618141264 4.87435293 35.538610537873396 139.7775788482759 4.87362761 35.538610537686885 139.77757884514327 3.29262763 35.53859090482195 139.77753617826951 3.29335295</gml:posList>
          </gml:LinearRing>
         </gml:exterior>
        </gml:Polygon>
       </gml:surfaceMember>
      </gml:MultiSurface>
     </core:lod2MultiSurface>
    </con:WallSurface>
   </core:boundary>
<core:boundary>
    <con:WallSurface gml:id="wall_HNAP0034_p2438_2">
     <core:lod2MultiSurface>
      <gml:MultiSurface>
       <gml:surfaceMember>
        <gml:Polygon gml:id="poly_HNAP0034_p2438_2">
         <gml:exterior>
          <gml:LinearRing gml:id="line_HNAP0034_p2438_2">
           <gml:posList>35.538610537873396 139.7775788482759 4.87362761 35.5386070035875 139.77758128256684 4.87359309 35.53860700340009 139.77758127943486 3.29259311 35.538610537686885 139.77757884514327 3.29262763 35.538610537873396 139.7775788482759 4.87362761</gml:posList>
          </gml:LinearRing>
         </gml:exterior>
        </gml:Polygon>
       </gml:surfaceMember>
      </gml:MultiSurface>
     </core:lod2MultiSurface>
    </con:WallSurface>
   </core:boundary>
</bldg:Building>
</core:cityObjectMember>
<core:appearanceMember><app:Appearance><app:theme>rgbTexture</app:theme><app:surfaceData><app:ParameterizedTexture><app:imageURI>53392642_bldg_6697_appearance/hnap0876.jpg</app:imageURI>
<app:textureParameterization>
      <app:TextureAssociation>
       <app:target>#poly_HNAP0034_p2438_2</app:target>
       <app:textureParameterization>
        <app:TexCoordList>
         <app:textureCoordinates>0.5533957 0.5833333 0.5435067 0.5833333 0.5435067 0.3010436 0.5533957 0.3010436 0.5533957 0.5833333</app:textureCoordinates>
         <app:textureCoordinates>0.5533957 0.5833333 0.5435067 0.5833333 0.5435067 0.3010436 0.5533957 0.3010436 0.5533957 0.5833333</app:textureCoordinates>
         <app:ring>#line_HNAP0034_p2438_2</app:ring>
         <app:ring>#line_HNAP0034_p2438_2</app:ring>
        </app:TexCoordList>
       </app:textureParameterization>
      </app:TextureAssociation>
     </app:textureParameterization>
<app:textureParameterization>
      <app:TextureAssociation>
       <app:target>#poly_HNAP0034_p2438_1</app:target>
       <app:textureParameterization>
        <app:TexCoordList>
         <app:textureCoordinates>0.4360396 0.3010436 0.4360396 0.5833333 0.3384615 0.5833333 0.3384615 0.3010436 0.4360396 0.3010436</app:textureCoordinates>
         <app:textureCoordinates>0.4360396 0.3010436 0.4360396 0.5833333 0.3384615 0.5833333 0.3384615 0.3010436 0.4360396 0.3010436</app:textureCoordinates>
         <app:ring>#line_HNAP0034_p2438_1</app:ring>
         <app:ring>#line_HNAP0034_p2438_1</app:ring>
        </app:TexCoordList>
       </app:textureParameterization>
      </app:TextureAssociation>
     </app:textureParameterization>
</app:ParameterizedTexture></app:surfaceData></app:Appearance></core:appearanceMember>
</core:CityModel>
