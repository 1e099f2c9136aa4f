<scene version="3.0.0">
    <!-- A spot light under the course integrator: the course models point lights and the hemisphere only -->
    <integrator type="course"/>
    <sensor type="perspective">
        <transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film>
    </sensor>
    <emitter type="spot" id="spot"><transform name="to_world"><lookat origin="0, 4, 2" target="0, 0, 0"/></transform></emitter>
    <shape type="sphere"/>
</scene>
