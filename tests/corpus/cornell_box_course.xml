<scene version="3.0.0">
    <!-- The same box brought to the lab: the course integrator, the hemisphere
         ambient and a point light where the area light was; seen from outside
         the red wall, whose twosided BSDF shades its back -->
    <integrator type="course"/>
    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world"><lookat origin="-3, 1.2, 2" target="0, 1, 0" up="0, 1, 0"/></transform>
        <sampler type="multijitter"><integer name="sample_count" value="4"/></sampler>
        <film type="hdrfilm"><integer name="width" value="20"/><integer name="height" value="16"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="hemisphere"/>
    <emitter type="point" id="light">
        <point name="position" x="0" y="1.9" z="0"/>
        <rgb name="intensity" value="1"/>
    </emitter>
    <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.74"/></bsdf>
    <bsdf type="twosided" id="red">
        <bsdf type="diffuse"><rgb name="reflectance" value="0.63, 0.07, 0.05"/></bsdf>
    </bsdf>
    <shape type="rectangle" id="floor">
        <transform name="to_world"><rotate x="1" angle="-90"/></transform>
        <ref name="bsdf" id="white"/>
    </shape>
    <shape type="rectangle" id="redwall">
        <transform name="to_world"><rotate y="1" angle="90"/><translate x="-1" y="1"/></transform>
        <ref name="bsdf" id="red"/>
    </shape>
    <shape type="obj" id="box">
        <string name="filename" value="meshes/cube_flat.obj"/>
        <transform name="to_world"><scale value="0.3"/><translate x="0.3" y="0.3"/></transform>
        <ref id="white"/>
    </shape>
</scene>
