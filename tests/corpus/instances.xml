<scene version="3.0.0">
    <!-- Instancing: a shape group placed three times, under Mitsuba's direct integrator -->
    <integrator type="direct"/>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world"><lookat origin="0, 2, 6" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="multijitter"><integer name="sample_count" value="4"/></sampler>
        <film type="hdrfilm"><integer name="width" value="24"/><integer name="height" value="16"/>
            <rfilter type="mitchell"/></film>
    </sensor>
    <emitter type="point"><point name="position" x="2" y="4" z="4"/><rgb name="intensity" value="40"/></emitter>
    <bsdf type="roughplastic" id="shiny"><rgb name="diffuse_reflectance" value="0.7, 0.3, 0.2"/></bsdf>
    <shape type="shapegroup" id="pair">
        <shape type="sphere"><float name="radius" value="0.5"/><ref id="shiny"/></shape>
        <shape type="ply">
            <string name="filename" value="meshes/ico.ply"/>
            <transform name="to_world"><scale value="0.3"/><translate y="0.8"/></transform>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.6, 0.3"/></bsdf>
        </shape>
    </shape>
    <shape type="instance"><ref id="pair"/><transform name="to_world"><translate x="-1.6"/></transform></shape>
    <shape type="instance"><ref id="pair"/></shape>
    <shape type="instance"><ref id="pair"/><transform name="to_world"><translate x="1.6"/></transform></shape>
</scene>
