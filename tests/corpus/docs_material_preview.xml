<scene version="3.0.0">
    <!-- Mitsuba's documentation style: a material and a shared include -->
    <path value="."/>
    <bsdf type="diffuse" id="object_bsdf">
        <rgb name="reflectance" value="0.2, 0.25, 0.7"/>
    </bsdf>
    <include filename="include/matpreview.xml"/>
</scene>
