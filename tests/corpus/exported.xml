<scene version="3.0.0">
    <!-- As an exporter writes it: ids everywhere, matrices, a twosided
         principled material, a binary PLY with face normals -->
    <integrator type="path" id="integrator"><integer name="max_depth" value="3"/></integrator>
    <sensor type="perspective" id="Camera">
        <float name="fov" value="39.6"/>
        <string name="fov_axis" value="x"/>
        <float name="near_clip" value="0.1"/>
        <float name="far_clip" value="100"/>
        <transform name="to_world">
            <matrix value="-0.670913 -0.356023 -0.650479 4.2 -0.741536 0.322116 0.588529 -3.8 0 0.877205 -0.480116 3.1 0 0 0 1"/>
        </transform>
        <sampler type="ldsampler" id="sampler"><integer name="sample_count" value="4"/></sampler>
        <film type="hdrfilm" id="film">
            <integer name="width" value="24"/><integer name="height" value="16"/>
            <rfilter type="gaussian"><float name="stddev" value="0.25"/></rfilter>
        </film>
    </sensor>
    <bsdf type="twosided" id="mat-Material">
        <bsdf type="principled">
            <rgb name="base_color" value="0.8, 0.2, 0.2"/>
            <float name="roughness" value="0.4"/>
            <float name="metallic" value="0.0"/>
        </bsdf>
    </bsdf>
    <emitter type="point" id="elm__Light">
        <point name="position" x="4.07" y="1.0" z="5.9"/>
        <rgb name="intensity" value="80"/>
    </emitter>
    <shape type="ply" id="elm__Icosphere">
        <string name="filename" value="meshes/ico.ply"/>
        <boolean name="face_normals" value="true"/>
        <transform name="to_world"><matrix value="1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1"/></transform>
        <ref id="mat-Material" name="bsdf"/>
    </shape>
</scene>
