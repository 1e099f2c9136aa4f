"""The lab's plugin protocol (plugins/protocol.py): one written place for the
pieces the integrator, the viewer, the sweep and the gate look for."""

import pytest


def test01_a_plugin_lacking_a_piece_is_told(mi):
    from mitsuba_phong.plugins.protocol import LabBSDF, LabIntegrator, implements, require

    with pytest.raises(TypeError, match="Half is a LabIntegrator but lacks notes .*term_aovs"):
        @implements(LabIntegrator)
        class Half(mi.SamplingIntegrator):
            def check(self, scene):
                pass

    @implements(LabBSDF)
    class NoGate(mi.BSDF):
        def has_highlight(self):
            return True

        def keep_highlight(self, keep):
            pass

        def switches(self):
            return {}

        def declared_parameters(self):
            return {}

    with pytest.raises(TypeError, match="NoGate is a LabBSDF but lacks m_gate \\(validate.KeyChecks"):
        require(NoGate(mi.Properties()))


def test02_the_shipped_plugins_provide_theirs(mi):
    from mitsuba_phong.plugins.protocol import LabBSDF, LabEmitter, LabIntegrator, provides

    bsdf = mi.load_dict({"type": "shading_model", "model": "ward"})
    assert type(bsdf).lab_protocol is LabBSDF and provides(bsdf, LabBSDF)
    assert provides(mi.load_dict({"type": "course_phong"}), LabBSDF)
    assert provides(mi.load_dict({"type": "course"}), LabIntegrator)
    assert provides(mi.load_dict({"type": "hemisphere"}), LabEmitter)
    assert not provides(mi.load_dict({"type": "diffuse"}), LabBSDF)
