<scene version="3.0.0">
    <!-- An area light nested in its shape (no id of its own) under the course integrator -->
    <integrator type="course"/>
    <sensor type="perspective">
        <transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film>
    </sensor>
    <shape type="sphere"/>
    <shape type="rectangle">
        <transform name="to_world"><translate y="2"/></transform>
        <emitter type="area"><rgb name="radiance" value="4"/></emitter>
    </shape>
</scene>
