<scene version="3.0.0">
    <!-- Hand-written: no integrator (Mitsuba's default: path), defaults, a
         mesh without normals or UVs, Mitsuba's BSDFs -->
    <default name="res" value="16"/>
    <default name="rough" value="0.2"/>
    <sensor type="perspective">
        <transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="stratified"><integer name="sample_count" value="4"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="lanczos"/></film>
    </sensor>
    <emitter type="point"><point name="position" x="2" y="3" z="4"/><rgb name="intensity" value="30"/></emitter>
    <emitter type="constant"><rgb name="radiance" value="0.1"/></emitter>
    <shape type="obj">
        <string name="filename" value="meshes/ico_bare.obj"/>
        <bsdf type="roughconductor">
            <string name="material" value="Au"/>
            <float name="alpha" value="$rough"/>
        </bsdf>
    </shape>
</scene>
